//! The built-in flight-computer stand-in: on the loopback bus it plays the peer,
//! flying the configured command profile, so `tvc-hil run` works on any machine.
//! It runs on its own thread and checks the E2E protection of what it receives,
//! as a real flight computer would. Under the batch clock it is played on the loop's own
//! thread instead ([`InProcessStandin`]), the same frames in the same order.

mod profile;

pub use profile::{Profile, ProfileStep, VehicleCommand, MAX_THROTTLE};

use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use can_protocol::{Database, E2eReceiver, E2eSender};
use ema_models::ParamError;
use hil_core::clock::{monotonic_ns, sleep_until_ns};
use hil_core::{Bus, CyclePeer, LoopbackBus};
use serde::Serialize;

use crate::protocol::TvcCommand;

/// What the stand-in saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct StandinReport {
    /// Commands sent.
    pub commands_sent: u64,
    /// SYNC frames sent (stepped clock).
    pub syncs_sent: u64,
    /// Frames received from the simulator.
    pub frames_received: u64,
    /// Received frames that failed the E2E check.
    pub e2e_errors: u64,
}

/// The command at time `t_s`: the last step at or before it.
pub fn command_at(steps: &[[f64; 3]], t_s: f64) -> TvcCommand {
    let step = steps.iter().take_while(|s| s[0] <= t_s).last();
    step.map_or(TvcCommand::default(), |s| TvcCommand { pitch_deg: s[1], yaw_deg: s[2] })
}

/// The largest commanded stand-in angle, deg: a gimbal deflection beyond a quarter turn is no
/// TVC command (commands between the gimbal limit and this are kept and clamped).
pub const MAX_ANGLE_DEG: f64 = 90.0;

/// Check `[standin] steps`: each finite, its time in `0..=max_time_s` and after the previous
/// step's, its angles at most [`MAX_ANGLE_DEG`] in magnitude. Angles beyond the gimbal limit
/// (`gimbal_limit_deg`, named in the refusal) are kept: the bench clamps every command to it.
pub fn check_steps(steps: &[[f64; 3]], max_time_s: f64, gimbal_limit_deg: f64) -> Result<(), ParamError> {
    let mut previous: Option<f64> = None;
    for (i, &[t, pitch, yaw]) in steps.iter().enumerate() {
        let key = format!("standin.steps[{i}]");
        if [t, pitch, yaw].iter().any(|v| !v.is_finite()) {
            return Err(ParamError::new(key, "must be finite"));
        }
        if !(0.0..=max_time_s).contains(&t) {
            return Err(ParamError::new(key, format!("time {t} s must be in 0..={max_time_s} s")));
        }
        if let Some(p) = previous.filter(|&p| t <= p) {
            return Err(ParamError::new(key, format!("time {t} s must be after the previous step's ({p} s)")));
        }
        previous = Some(t);
        if let Some(angle) = [pitch, yaw].into_iter().find(|a| a.abs() > MAX_ANGLE_DEG) {
            return Err(ParamError::new(
                key,
                format!(
                    "{angle} deg is no gimbal command: at most {MAX_ANGLE_DEG} deg in magnitude (commands beyond \
                     stand.gimbal_limit_deg, {gimbal_limit_deg} deg, are clamped to it)"
                ),
            ));
        }
    }
    Ok(())
}

/// The indices of the steps commanding more than `gimbal_limit_deg` on an axis.
pub fn steps_beyond(steps: &[[f64; 3]], gimbal_limit_deg: f64) -> Vec<usize> {
    let beyond = |s: &[f64; 3]| s[1].abs() > gimbal_limit_deg || s[2].abs() > gimbal_limit_deg;
    steps.iter().enumerate().filter(|(_, s)| beyond(s)).map(|(i, _)| i).collect()
}

/// The stand-in's end of the loopback bus: the flight computer it plays.
struct StandinPeer {
    bus: LoopbackBus,
    db: Database,
    cmd: usize,
    sync: usize,
    state: usize,
    /// TVC_VEHICLE_CMD, when the profile commands the vehicle.
    vehicle_cmd: Option<usize>,
    vehicle_sender: E2eSender,
    cmd_sender: E2eSender,
    receivers: Vec<E2eReceiver>,
    report: StandinReport,
}

impl StandinPeer {
    fn send_command(&mut self, command: TvcCommand) {
        let TvcCommand { pitch_deg, yaw_deg } = command;
        let m = &self.db.messages[self.cmd];
        let mut frame = m.new_frame();
        if let (Some(p), Some(y)) = (m.signal("PitchCmd"), m.signal("YawCmd")) {
            p.encode(frame.data_mut(), pitch_deg);
            y.encode(frame.data_mut(), yaw_deg);
        }
        self.cmd_sender.seal(m, &mut frame);
        if self.bus.send(&frame).is_ok() {
            self.report.commands_sent += 1;
        }
    }

    fn send_vehicle(&mut self, command: VehicleCommand) {
        let Some(index) = self.vehicle_cmd else { return };
        let m = &self.db.messages[index];
        let mut frame = m.new_frame();
        let bit = |on: bool| if on { 1.0 } else { 0.0 };
        for (name, value) in [
            ("Throttle", command.throttle),
            ("EngineOn", bit(command.engine_on)),
            ("LegsDeploy", bit(command.legs_deploy)),
        ] {
            if let Some(s) = m.signal(name) {
                s.encode(frame.data_mut(), value);
            }
        }
        self.vehicle_sender.seal(m, &mut frame);
        if self.bus.send(&frame).is_ok() {
            self.report.commands_sent += 1;
        }
    }

    /// The commands of model time `t_s`: the gimbal's, then the vehicle's when there is one.
    fn send_commands(&mut self, profile: &Profile, t_s: f64) {
        self.send_command(profile.angles_at(t_s));
        if let Some(vehicle) = profile.vehicle_at(t_s) {
            self.send_vehicle(vehicle);
        }
    }

    fn send_sync(&mut self, k: u64) {
        let m = &self.db.messages[self.sync];
        let mut frame = m.new_frame();
        if let Some(s) = m.signal("SyncCounter") {
            s.encode_raw(frame.data_mut(), k & 0xFF);
        }
        if self.bus.send(&frame).is_ok() {
            self.report.syncs_sent += 1;
        }
    }

    /// Drain received frames; returns the SimCycle of the last TVC_STATE seen.
    fn drain(&mut self) -> Option<u64> {
        let mut last_state_cycle = None;
        while let Ok(Some(rx)) = self.bus.try_recv() {
            self.report.frames_received += 1;
            let Some(index) = self.db.index_of_id(rx.frame.id()) else { continue };
            let m = &self.db.messages[index];
            if m.e2e.is_some() && self.receivers[index].check(m, &rx.frame).is_err() {
                self.report.e2e_errors += 1;
            }
            if index == self.state {
                last_state_cycle = m.signal("SimCycle").map(|s| s.decode_raw(rx.frame.data()));
            }
        }
        last_state_cycle
    }
}

/// The stand-in's peer on `bus` flying `profile`; refused when the DBC lacks a message it
/// needs (TVC_CMD, SYNC, TVC_STATE; TVC_VEHICLE_CMD for a profile that commands the vehicle).
fn peer(bus: LoopbackBus, db: Database, profile: &Profile) -> std::io::Result<StandinPeer> {
    let (Some(cmd), Some(sync), Some(state)) =
        (db.message_index("TVC_CMD"), db.message_index("SYNC"), db.message_index("TVC_STATE"))
    else {
        return Err(std::io::Error::other("the DBC lacks TVC_CMD, SYNC or TVC_STATE"));
    };
    let vehicle_cmd = match (profile.commands_vehicle(), db.message_index("TVC_VEHICLE_CMD")) {
        (false, _) => None,
        (true, Some(index)) => Some(index),
        (true, None) => {
            return Err(std::io::Error::other("the profile commands the vehicle but the DBC lacks TVC_VEHICLE_CMD"))
        }
    };
    let receivers = vec![E2eReceiver::new(1); db.messages.len()];
    Ok(StandinPeer {
        bus,
        db,
        cmd,
        sync,
        state,
        vehicle_cmd,
        vehicle_sender: E2eSender::default(),
        cmd_sender: E2eSender::default(),
        receivers,
        report: StandinReport::default(),
    })
}

/// Start the stand-in on `bus` (the far end of the simulator's loopback bus).
/// `stepped`: drive the simulator's stepped clock for `cycles` cycles, one SYNC
/// each, waiting for each cycle's TVC_STATE. Otherwise send a command every
/// period until the simulator closes its end.
pub fn spawn(
    bus: LoopbackBus,
    db: Database,
    profile: Profile,
    period_s: f64,
    stepped: bool,
    cycles: u64,
) -> std::io::Result<JoinHandle<StandinReport>> {
    let mut peer = peer(bus, db, &profile)?;
    std::thread::Builder::new().name("fc-standin".into()).spawn(move || {
        if stepped {
            run_stepped(&mut peer, &profile, period_s, cycles);
        } else {
            run_realtime(&mut peer, &profile, period_s);
        }
        peer.report
    })
}

/// The stand-in of a batch run, played on the loop's thread ([`CyclePeer`]): before cycle k
/// the commands of model time k·period and SYNC k, after it the telemetry drained, as the
/// stepped stand-in does on its own thread.
pub struct InProcessStandin {
    peer: StandinPeer,
    profile: Profile,
    period_s: f64,
}

impl std::fmt::Debug for InProcessStandin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InProcessStandin").field("report", &self.peer.report).finish_non_exhaustive()
    }
}

impl InProcessStandin {
    /// The stand-in on `bus` (the far end of the simulator's loopback bus) flying `profile`.
    pub fn new(bus: LoopbackBus, db: Database, profile: Profile, period_s: f64) -> std::io::Result<Self> {
        Ok(InProcessStandin { peer: peer(bus, db, &profile)?, profile, period_s })
    }

    /// What it saw.
    pub fn report(&self) -> StandinReport {
        self.peer.report
    }
}

impl CyclePeer for InProcessStandin {
    fn before_cycle(&mut self, cycle: u64) {
        self.peer.send_commands(&self.profile, cycle as f64 * self.period_s);
        self.peer.send_sync(cycle);
    }

    fn after_cycle(&mut self, _cycle: u64) {
        self.peer.drain();
    }
}

fn run_stepped(peer: &mut StandinPeer, profile: &Profile, period_s: f64, cycles: u64) {
    for k in 0..cycles {
        peer.send_commands(profile, k as f64 * period_s);
        peer.send_sync(k);
        let give_up = Instant::now() + Duration::from_secs(5);
        loop {
            if peer.drain() == Some(k & 0xFFFF) {
                break;
            }
            if peer.bus.peer_gone() || Instant::now() > give_up {
                return;
            }
            std::thread::sleep(Duration::from_micros(20));
        }
    }
}

fn run_realtime(peer: &mut StandinPeer, profile: &Profile, period_s: f64) {
    let _ = hil_core::clock::minimise_timer_slack();
    let period_ns = (period_s * 1e9) as i64;
    let start = monotonic_ns();
    let mut k = 0i64;
    while !peer.bus.peer_gone() {
        let t_s = (k * period_ns) as f64 * 1e-9;
        peer.send_commands(profile, t_s);
        peer.drain();
        k += 1;
        sleep_until_ns(start + k * period_ns);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_holds_each_step_until_the_next() {
        let steps = [[0.0, 0.0, 0.0], [0.3, 1.0, 0.0], [1.0, 1.0, -1.0]];
        let cmd = |pitch_deg, yaw_deg| TvcCommand { pitch_deg, yaw_deg };
        assert_eq!(command_at(&steps, 0.29), cmd(0.0, 0.0));
        assert_eq!(command_at(&steps, 0.3), cmd(1.0, 0.0));
        assert_eq!(command_at(&steps, 5.0), cmd(1.0, -1.0));
        assert_eq!(command_at(&[], 1.0), cmd(0.0, 0.0));
    }
}
