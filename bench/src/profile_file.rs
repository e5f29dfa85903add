//! A scripted command profile file (`tvc-hil run --profile FILE`): `[[command]]` tables of
//! time-tagged gimbal commands and, optionally, vehicle commands, read into the stand-in's
//! [`Profile`].

use serde::Deserialize;

use crate::config::{parse_toml, ConfigError, MAX_DURATION_S};
use crate::protocol::TvcCommand;
use crate::standin::{Profile, ProfileStep, VehicleCommand, MAX_THROTTLE};

/// One `[[command]]` table of a profile file.
#[derive(Debug, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct CommandRow {
    /// Model time, s (0..=1e7, strictly increasing).
    t_s: f64,
    /// Pitch command, deg.
    pitch_deg: f64,
    /// Yaw command, deg.
    yaw_deg: f64,
    /// Throttle, fraction of rated thrust (with `engine_on`: sends TVC_VEHICLE_CMD).
    throttle: Option<f64>,
    /// Engine on.
    engine_on: Option<bool>,
    /// Deploy the legs.
    legs_deploy: Option<bool>,
}

/// A profile file: `[[command]]` tables.
#[derive(Debug, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct ProfileFile {
    command: Vec<CommandRow>,
}

/// Parse and check a profile file's TOML text; `file` names it in errors. The angles
/// are checked as `[standin] steps` are (`gimbal_limit_deg` named in the refusal).
pub fn profile_from_toml(text: &str, file: &str, gimbal_limit_deg: f64) -> Result<Profile, ConfigError> {
    let parsed: ProfileFile = parse_toml(text, file)?;
    let key_error = |key: String, reason: String| ConfigError::Key { file: file.to_string(), key, reason };
    if parsed.command.is_empty() {
        return Err(key_error("command".into(), "needs at least one [[command]] table".into()));
    }
    let angles: Vec<[f64; 3]> = parsed.command.iter().map(|c| [c.t_s, c.pitch_deg, c.yaw_deg]).collect();
    crate::standin::check_steps(&angles, MAX_DURATION_S, gimbal_limit_deg)
        .map_err(|e| key_error(e.field.replace("standin.steps", "command"), e.reason))?;
    let mut steps = Vec::with_capacity(parsed.command.len());
    for (i, row) in parsed.command.iter().enumerate() {
        let given = [row.throttle.is_some(), row.engine_on.is_some(), row.legs_deploy.is_some()];
        let vehicle = if given.iter().any(|&g| g) {
            let throttle = row.throttle.unwrap_or(0.0);
            if !throttle.is_finite() || throttle.abs() > MAX_THROTTLE {
                return Err(key_error(
                    format!("command[{i}].throttle"),
                    format!("must be finite and at most {MAX_THROTTLE} in magnitude, got {throttle}"),
                ));
            }
            Some(VehicleCommand {
                throttle,
                engine_on: row.engine_on.unwrap_or(throttle > 0.0),
                legs_deploy: row.legs_deploy.unwrap_or(false),
            })
        } else {
            None
        };
        steps.push(ProfileStep {
            t_s: row.t_s,
            angles: TvcCommand { pitch_deg: row.pitch_deg, yaw_deg: row.yaw_deg },
            vehicle,
        });
    }
    Ok(Profile { steps })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_profile_file_holds_each_command_until_the_next() {
        let text = "[[command]]\nt_s = 0.0\npitch_deg = 0.5\nyaw_deg = 0.0\n\
                    [[command]]\nt_s = 1.0\npitch_deg = -1.0\nyaw_deg = 2.0\nthrottle = 0.7\nlegs_deploy = true\n";
        let p = profile_from_toml(text, "p.toml", 6.0).unwrap();
        assert_eq!(p.angles_at(0.99), TvcCommand { pitch_deg: 0.5, yaw_deg: 0.0 });
        assert_eq!(p.angles_at(1.0), TvcCommand { pitch_deg: -1.0, yaw_deg: 2.0 });
        assert_eq!(p.vehicle_at(0.5), None);
        let v = VehicleCommand { throttle: 0.7, engine_on: true, legs_deploy: true };
        assert_eq!(p.vehicle_at(3.0), Some(v));
        assert!(p.commands_vehicle());
    }

    #[test]
    fn a_bad_profile_names_the_row_and_the_reason() {
        let err = |text: &str| profile_from_toml(text, "p.toml", 6.0).unwrap_err().to_string();
        let e = err("[[command]]\nt_s = 1.0\npitch_deg = 0.0\nyaw_deg = 0.0\n[[command]]\nt_s = 0.5\npitch_deg = 0.0\nyaw_deg = 0.0\n");
        assert!(e.contains("command[1]") && e.contains("after the previous"), "{e}");
        let e = err("[[command]]\nt_s = 0.0\npitch_deg = 0.0\nyaw_deg = 0.0\nthrottle = 9.0\n");
        assert!(e.contains("command[0].throttle"), "{e}");
        let e = err("[[command]]\nt_s = 0.0\npitch_deg = 0.0\nyaw = 0.0\n");
        assert!(e.contains("p.toml") && e.contains("yaw"), "{e}");
        assert!(err("").contains("command"));
    }
}
