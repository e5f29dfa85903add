//! How the bench talks on the bus: one [`Protocol`] trait with two bindings, the reference
//! protocol ([`reference`]: `tvc_bench.dbc`, or any DBC with its message and signal names)
//! and the user protocols ([`crate::mapping`]: any DBC plus a TOML mapping). Both resolve
//! names to indices once, at start: receiving and sending never search by string or allocate.
//! What they share is here: the requests a valid frame makes ([`Inbound`]), the receive
//! counters, and the E2E acceptance check.

mod landing;
pub mod reference;

use can_protocol::{CanId, Database, E2eError, E2eReceiver, Frame, MessageDef};
use hil_core::{FrameKind, RxFrame};
use serde::{Deserialize, Serialize};
use thiserror::Error;
use vehicle_loop::vehicle::{VehicleCommand, MAX_RCS};

use crate::signals::Snapshot;

pub use reference::ReferenceProtocol;

/// A protocol binding: what the bench receives and sends, and how it counts.
pub trait Protocol: std::fmt::Debug + Send {
    /// Classify and check one received frame; what a valid one asks is returned (a user
    /// protocol's frame may ask several things: a command, both actuators' demands, a fault).
    fn receive(&mut self, rx: &RxFrame) -> (FrameKind, Inbounds);
    /// Queue the frames due at the end of the cycle `snapshot` describes.
    fn transmit(&mut self, snapshot: &Snapshot, out: &mut dyn FnMut(Frame));
    /// Receive counters.
    fn counters(&self) -> RxCounters;
    /// Sent values clamped to their DBC range so far.
    fn tx_clamped(&self) -> u64;
    /// The DBC in use.
    fn database(&self) -> &Database;
    /// A message the bench sends or receives as CAN FD, if any (the interface must carry FD).
    fn fd_message(&self) -> Option<&str>;
    /// The received messages whose arrival period the runner records.
    fn periodic_rx(&self) -> Vec<(CanId, String)>;
}

/// What one received frame asks of the bench: at most a command, two torque demands, two
/// voltage demands, a fault switch and a vehicle command.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Inbounds {
    items: [Option<Inbound>; 7],
    len: usize,
}

impl Inbounds {
    /// One request.
    pub fn one(inbound: Inbound) -> Self {
        let mut inbounds = Inbounds::default();
        inbounds.push(inbound);
        inbounds
    }
    pub(crate) fn push(&mut self, inbound: Inbound) {
        if let Some(slot) = self.items.get_mut(self.len) {
            *slot = Some(inbound);
            self.len += 1;
        }
    }
    /// The requests, in the order the frame's mapping lists them.
    pub fn iter(&self) -> impl Iterator<Item = Inbound> + '_ {
        self.items[..self.len].iter().flatten().copied()
    }
}

/// The DBC lacks something the bench needs.
#[derive(Debug, Error)]
pub enum ProtocolError {
    /// A message is missing.
    #[error("the DBC has no message `{0}`, which the bench needs")]
    MissingMessage(&'static str),
    /// A signal is missing.
    #[error("DBC message `{message}` has no signal `{signal}`, which the bench needs")]
    MissingSignal {
        /// Message name.
        message: &'static str,
        /// Signal name.
        signal: &'static str,
    },
    /// A command or telemetry message has no counter/CRC pair.
    #[error("DBC message `{0}` must carry E2E protection (signals `Counter` and `CRC`)")]
    Unprotected(&'static str),
}

/// What happened to received frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RxCounters {
    /// Frames received.
    pub frames: u64,
    /// TVC commands accepted.
    pub cmd_accepted: u64,
    /// Commands rejected for a bad CRC.
    pub bad_crc: u64,
    /// Commands rejected for a repeated or jumping counter.
    pub bad_counter: u64,
    /// Frames with an identifier the bench does not receive.
    pub unknown_id: u64,
    /// Frames of a known message with the wrong length.
    pub bad_dlc: u64,
    /// SYNC frames.
    pub sync: u64,
    /// SYNC counter gaps (SYNCs lost or repeated on the way).
    pub sync_gaps: u64,
    /// FAULT_CMD frames received.
    pub fault_cmds: u64,
    /// EMA*_DEMAND and EMA*_VOLTAGE frames accepted (E2E good).
    pub demand_accepted: u64,
    /// Vehicle commands (`TVC_VEHICLE_CMD`, or a user message driving `vehicle.*_cmd`) accepted.
    #[serde(default)]
    pub vehicle_cmd_accepted: u64,
    /// Vehicle commands rejected by their E2E check (bad CRC or counter; also counted in
    /// `bad_crc`/`bad_counter`): dropped, the command in force holds.
    #[serde(default)]
    pub vehicle_cmd_e2e_errors: u64,
}

/// What a valid received frame asks of the bench.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Inbound {
    /// A TVC command.
    Command(TvcCommand),
    /// A motor torque demand from actuator `actuator`'s board (`EMA*_DEMAND`).
    TorqueDemand {
        /// 0: EMA1, 1: EMA2.
        actuator: usize,
        /// N·m.
        torque_n_m: f64,
    },
    /// Rotor-frame voltages from actuator `actuator`'s board (`EMA*_VOLTAGE`).
    VoltageDemand {
        /// 0: EMA1, 1: EMA2.
        actuator: usize,
        /// `[v_d, v_q]`, V.
        volts_dq: [f64; 2],
    },
    /// Phase voltages from actuator `actuator`'s board (a user protocol's `emaN.voltage_a_v` …).
    PhaseVoltageDemand {
        /// 0: EMA1, 1: EMA2.
        actuator: usize,
        /// `[v_a, v_b, v_c]`, V.
        volts_abc: [f64; 3],
    },
    /// The flight computer's vehicle command (`TVC_VEHICLE_CMD`): the parts in `fields`
    /// replace those of the command in force, the others hold.
    Vehicle {
        /// The command (only the parts in `fields` mean anything).
        command: VehicleCommand,
        /// Which parts the frame carries.
        fields: VehicleFields,
    },
    /// Switch fault `index` of the configuration on or off (`FAULT_CMD`).
    Fault {
        /// Index in the `[[fault]]` list.
        index: u8,
        /// On or off.
        active: bool,
    },
}

/// Which parts of a vehicle command a frame carries: the reference protocol's
/// `TVC_VEHICLE_CMD` all of them, a user protocol the `vehicle.*_cmd` inputs it maps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct VehicleFields(u16);

impl VehicleFields {
    const THROTTLE: u16 = 1;
    const ENGINE_ON: u16 = 2;
    const LEGS_DEPLOY: u16 = 4;
    const RCS: u16 = 8;

    /// Every part.
    pub const ALL: VehicleFields = VehicleFields((Self::RCS << MAX_RCS) - 1);

    /// No part.
    pub fn none() -> Self {
        VehicleFields(0)
    }
    /// With the throttle.
    pub fn with_throttle(self) -> Self {
        VehicleFields(self.0 | Self::THROTTLE)
    }
    /// With the engine's on/off.
    pub fn with_engine_on(self) -> Self {
        VehicleFields(self.0 | Self::ENGINE_ON)
    }
    /// With the legs' deployment.
    pub fn with_legs_deploy(self) -> Self {
        VehicleFields(self.0 | Self::LEGS_DEPLOY)
    }
    /// With RCS thruster `n` (0-based; beyond [`MAX_RCS`]: unchanged).
    pub fn with_rcs(self, n: usize) -> Self {
        if n < MAX_RCS {
            VehicleFields(self.0 | (Self::RCS << n))
        } else {
            self
        }
    }
    /// Whether any part is there.
    pub fn any(self) -> bool {
        self.0 != 0
    }
    /// `held` with the parts of `new` this frame carries.
    pub fn merge(self, held: &VehicleCommand, new: &VehicleCommand) -> VehicleCommand {
        let has = |bit: u16| self.0 & bit != 0;
        let mut out = *held;
        if has(Self::THROTTLE) {
            out.throttle = new.throttle;
        }
        if has(Self::ENGINE_ON) {
            out.engine_on = new.engine_on;
        }
        if has(Self::LEGS_DEPLOY) {
            out.legs_deploy = new.legs_deploy;
        }
        for n in 0..MAX_RCS {
            if has(Self::RCS << n) {
                out.rcs_on[n] = new.rcs_on[n];
            }
        }
        out
    }
}

/// A received TVC command, deg.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TvcCommand {
    /// Pitch, deg.
    pub pitch_deg: f64,
    /// Yaw, deg.
    pub yaw_deg: f64,
}

/// Check a protected command-like frame (TVC_CMD, a board's demand) and count a rejection
/// as a bad CRC (a wrong data ID nibble too: both say the frame is not what we expect) or a
/// bad counter; true when accepted.
pub(crate) fn e2e_accepts(
    receiver: &mut E2eReceiver,
    m: &MessageDef,
    frame: &Frame,
    counters: &mut RxCounters,
) -> bool {
    match receiver.check(m, frame) {
        Ok(()) => true,
        Err(E2eError::BadCrc { .. }) | Err(E2eError::WrongDataId { .. }) => {
            counters.bad_crc += 1;
            false
        }
        Err(E2eError::RepeatedCounter(_)) | Err(E2eError::CounterJump { .. }) | Err(E2eError::InvalidCounter(_)) => {
            counters.bad_counter += 1;
            false
        }
    }
}

/// [`e2e_accepts`] for a vehicle command: a rejection also counts as
/// `vehicle_cmd_e2e_errors`; an acceptance as `vehicle_cmd_accepted`.
pub(crate) fn vehicle_cmd_accepts(
    receiver: &mut E2eReceiver,
    m: &MessageDef,
    frame: &Frame,
    counters: &mut RxCounters,
) -> bool {
    let accepted = e2e_accepts(receiver, m, frame, counters);
    if accepted {
        counters.vehicle_cmd_accepted += 1;
    } else {
        counters.vehicle_cmd_e2e_errors += 1;
    }
    accepted
}

/// Cycles between two sends of a message with this cycle time (at least every cycle).
pub(crate) fn every_cycles(m: &MessageDef, period_s: f64) -> u64 {
    let cycle_s = f64::from(m.cycle_time_ms.unwrap_or(0)) / 1000.0;
    ((cycle_s / period_s).round() as u64).max(1)
}
