//! The reference protocol's landing messages: the flight computer's `TVC_VEHICLE_CMD`
//! (engine, throttle, legs, RCS; E2E like `TVC_CMD`, its own counter) and the landing
//! telemetry `VEH_LEG1`..`VEH_LEG4` and `VEH_LANDING`, sent only when the vehicle has legs
//! or a ground.

use can_protocol::{Database, E2eReceiver, Frame, MessageDef};
use vehicle_loop::vehicle::{VehicleCommand, MAX_RCS};

use super::reference::{Gate, VehicleSignals};
use super::{Inbound, ProtocolError, VehicleFields};
use crate::signals::Snapshot;

/// The name of the vehicle command message.
pub(crate) const VEHICLE_CMD: &str = "TVC_VEHICLE_CMD";

/// `TVC_VEHICLE_CMD`'s RCS bits, thruster 1 first.
const RCS_SIGNALS: [&str; MAX_RCS] = ["Rcs1", "Rcs2", "Rcs3", "Rcs4", "Rcs5", "Rcs6", "Rcs7", "Rcs8"];

fn legs(s: &Snapshot) -> usize {
    s.vehicle.as_ref().map_or(0, |v| v.landing.leg_count)
}

/// The landing telemetry, after the other vehicle messages (so that their phases stay).
pub(crate) const LANDING_MESSAGES: [(&str, VehicleSignals, Gate); 5] = [
    ("VEH_LEG1", &LEG_SIGNALS[0], |s| legs(s) > 0),
    ("VEH_LEG2", &LEG_SIGNALS[1], |s| legs(s) > 1),
    ("VEH_LEG3", &LEG_SIGNALS[2], |s| legs(s) > 2),
    ("VEH_LEG4", &LEG_SIGNALS[3], |s| legs(s) > 3),
    (
        "VEH_LANDING",
        &[
            ("HeightAboveGround", "vehicle.height_above_ground_m"),
            ("Clearance", "vehicle.clearance_m"),
            ("ContactsTouching", "vehicle.contacts_touching"),
            ("Touchdown", "vehicle.touchdown"),
            ("EngineOn", "vehicle.engine_on"),
            ("ThrottleTarget", "vehicle.throttle_target"),
            ("RcsFiring", "vehicle.rcs_firing_bits"),
            ("RcsPropellant", "vehicle.rcs_propellant_kg"),
        ],
        |s| s.vehicle.as_ref().is_some_and(|v| v.landing.has_ground || v.landing.leg_count > 0),
    ),
];

const fn leg_signals(
    lambda: &'static str,
    latched: &'static str,
    contact: &'static str,
    tip: &'static str,
    load: &'static str,
) -> [(&'static str, &'static str); 5] {
    [("Lambda", lambda), ("Latched", latched), ("Contact", contact), ("TipHeight", tip), ("Load", load)]
}

const LEG_SIGNALS: [[(&str, &str); 5]; 4] = [
    leg_signals(
        "vehicle.leg1_lambda_rad",
        "vehicle.leg1_latched",
        "vehicle.leg1_contact",
        "vehicle.leg1_tip_height_m",
        "vehicle.leg1_load_n",
    ),
    leg_signals(
        "vehicle.leg2_lambda_rad",
        "vehicle.leg2_latched",
        "vehicle.leg2_contact",
        "vehicle.leg2_tip_height_m",
        "vehicle.leg2_load_n",
    ),
    leg_signals(
        "vehicle.leg3_lambda_rad",
        "vehicle.leg3_latched",
        "vehicle.leg3_contact",
        "vehicle.leg3_tip_height_m",
        "vehicle.leg3_load_n",
    ),
    leg_signals(
        "vehicle.leg4_lambda_rad",
        "vehicle.leg4_latched",
        "vehicle.leg4_contact",
        "vehicle.leg4_tip_height_m",
        "vehicle.leg4_load_n",
    ),
];

/// `TVC_VEHICLE_CMD` resolved in the DBC: optional (a DBC without it commands no vehicle);
/// when present it must be protected and have the throttle, engine and legs signals; each
/// RCS bit is optional (a thruster without one is never commanded on).
#[derive(Debug)]
pub(crate) struct VehicleCmdMessage {
    pub(crate) index: usize,
    throttle: usize,
    engine_on: usize,
    legs_deploy: usize,
    rcs: [Option<usize>; MAX_RCS],
    pub(crate) e2e: E2eReceiver,
}

impl VehicleCmdMessage {
    /// The message in `db`, if it has one.
    pub(crate) fn resolve(db: &Database, max_counter_jump: u16) -> Result<Option<Self>, ProtocolError> {
        let Some(index) = db.message_index(VEHICLE_CMD) else { return Ok(None) };
        let m = &db.messages[index];
        if m.e2e.is_none() {
            return Err(ProtocolError::Unprotected(VEHICLE_CMD));
        }
        let signal = |name: &'static str| {
            m.signal_index(name).ok_or(ProtocolError::MissingSignal { message: VEHICLE_CMD, signal: name })
        };
        Ok(Some(VehicleCmdMessage {
            index,
            throttle: signal("Throttle")?,
            engine_on: signal("EngineOn")?,
            legs_deploy: signal("LegsDeploy")?,
            rcs: RCS_SIGNALS.map(|name| m.signal_index(name)),
            e2e: E2eReceiver::new(max_counter_jump),
        }))
    }

    /// What an accepted frame commands (every part: the message carries them all).
    pub(crate) fn decode(&self, m: &MessageDef, frame: &Frame) -> Inbound {
        let data = frame.data();
        let bit = |i: usize| m.signals[i].decode_raw(data) != 0;
        let mut command = VehicleCommand {
            engine_on: bit(self.engine_on),
            throttle: m.signals[self.throttle].decode(data),
            legs_deploy: bit(self.legs_deploy),
            rcs_on: [false; MAX_RCS],
        };
        for (on, signal) in command.rcs_on.iter_mut().zip(self.rcs) {
            *on = signal.is_some_and(bit);
        }
        Inbound::Vehicle { command, fields: VehicleFields::ALL }
    }
}
