//! The command profile the stand-in flies: the configuration's `[standin] steps` (angles
//! only), or a scripted profile file of time-tagged commands (`tvc-hil run --profile FILE`)
//! that may also command the vehicle (TVC_VEHICLE_CMD: throttle, engine on, legs), read by
//! [`crate::profile_file`].

use crate::protocol::TvcCommand;

/// What the flight computer commands the vehicle (TVC_VEHICLE_CMD), held until the next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleCommand {
    /// Thrust as a fraction of the rated thrust.
    pub throttle: f64,
    /// The engine on.
    pub engine_on: bool,
    /// Deploy the landing legs (latched by the vehicle).
    pub legs_deploy: bool,
}

/// One time-tagged step of a profile, held until the next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfileStep {
    /// Model time it starts at, s.
    pub t_s: f64,
    /// The gimbal command.
    pub angles: TvcCommand,
    /// The vehicle command from this step on (`None`: the previous one stays).
    pub vehicle: Option<VehicleCommand>,
}

/// A command profile: steps in strictly increasing time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Profile {
    /// The steps.
    pub steps: Vec<ProfileStep>,
}

impl Profile {
    /// The profile of `[standin] steps` (`[t_s, pitch_deg, yaw_deg]`).
    pub fn from_steps(steps: &[[f64; 3]]) -> Self {
        let steps = steps
            .iter()
            .map(|&[t_s, pitch_deg, yaw_deg]| ProfileStep {
                t_s,
                angles: TvcCommand { pitch_deg, yaw_deg },
                vehicle: None,
            })
            .collect();
        Profile { steps }
    }

    /// Whether any step commands the vehicle.
    pub fn commands_vehicle(&self) -> bool {
        self.steps.iter().any(|s| s.vehicle.is_some())
    }

    /// The gimbal command at `t_s`: the last step at or before it (zero before the first).
    pub fn angles_at(&self, t_s: f64) -> TvcCommand {
        self.steps.iter().take_while(|s| s.t_s <= t_s).last().map_or(TvcCommand::default(), |s| s.angles)
    }

    /// The vehicle command at `t_s`: the last one given at or before it.
    pub fn vehicle_at(&self, t_s: f64) -> Option<VehicleCommand> {
        self.steps.iter().take_while(|s| s.t_s <= t_s).filter_map(|s| s.vehicle).last()
    }
}

/// The largest throttle a profile may command in magnitude (TVC_VEHICLE_CMD.Throttle's range).
pub const MAX_THROTTLE: f64 = 3.2767;
