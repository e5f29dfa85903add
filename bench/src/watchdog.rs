//! The command watchdog: trips when one of the peers the bench depends on has sent nothing
//! valid for `timeout_cycles` cycles since its last frame (each peer armed by its first),
//! and recovers once none is silent. The peers: the flight computer (TVC commands; expected
//! when an actuator is at the `flight_computer` cut point) and the board of each actuator at
//! a board cut point (its demands). What a trip does is the bench's ([`crate::system`]).
//!
//! The flight computer's vehicle command (`TVC_VEHICLE_CMD`: engine, throttle, legs, RCS) is
//! not watched, by choice: when it falls silent the last valid command holds (the engine keeps
//! its throttle, thrusters keep firing or not). The watchdog protects the hardware under test
//! (the actuators and their boards); the engine, legs and RCS are simulated, and what a vehicle
//! does when its flight computer stops (an engine-safe or abort sequence) belongs to the flight
//! computer and the vehicle's own safety chain, which a bench that cut the engine itself would
//! mask. The same flight computer sends TVC_CMD, so its silence still trips the watchdog through
//! that, and `TVC_STATE.Watchdog` tells the test rig.

use serde::{Deserialize, Serialize};

use crate::config::{CutPoint, SafeAction, WatchdogConfig};

/// What the command watchdog did in a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WatchdogReport {
    /// The safe action configured.
    pub safe_action: SafeAction,
    /// Cycles without a valid command that trip it.
    pub timeout_cycles: u64,
    /// Times it tripped.
    pub trips: u64,
    /// Times valid commands came back after a trip.
    pub recoveries: u64,
    /// Tripped at the end of the run.
    pub tripped: bool,
    /// Cycle of the first trip.
    pub first_trip_cycle: Option<u64>,
}

/// A peer the watchdog watches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WatchedPeer {
    /// The flight computer (TVC commands).
    FlightComputer,
    /// The board of actuator `k` (its demands).
    Board(usize),
}

impl WatchedPeer {
    fn index(self) -> usize {
        match self {
            WatchedPeer::FlightComputer => 0,
            WatchedPeer::Board(k) => 1 + k,
        }
    }
}

/// What a cycle's check found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WatchdogEvent {
    /// Nothing changed.
    Quiet,
    /// A watched peer fell silent: apply this safe action.
    Tripped(SafeAction),
    /// Every watched peer is talking again.
    Recovered,
}

/// The watchdog's state.
#[derive(Clone, Debug)]
pub struct Watchdog {
    /// Per [`WatchedPeer`], the cycle of its last valid command or demand.
    last_seen: [Option<u64>; 3],
    /// Which peers sent something valid this cycle.
    seen_this_cycle: [bool; 3],
    /// Which peers the bench depends on, from the cut points.
    expected: [bool; 3],
    report: WatchdogReport,
}

impl Watchdog {
    /// A watchdog for `config` at loop period `period_s`, watching the peers `cut_points` make
    /// the bench depend on.
    pub fn new(config: &WatchdogConfig, period_s: f64, cut_points: [CutPoint; 2]) -> Self {
        let timeout_cycles = ((config.command_timeout_s / period_s) - 1e-9).ceil().max(1.0) as u64;
        Watchdog {
            last_seen: [None; 3],
            seen_this_cycle: [false; 3],
            expected: [
                cut_points.contains(&CutPoint::FlightComputer),
                cut_points[0] != CutPoint::FlightComputer,
                cut_points[1] != CutPoint::FlightComputer,
            ],
            report: WatchdogReport {
                safe_action: config.safe_action,
                timeout_cycles,
                trips: 0,
                recoveries: 0,
                tripped: false,
                first_trip_cycle: None,
            },
        }
    }

    /// `peer` sent a valid command or demand this cycle.
    pub fn saw(&mut self, peer: WatchedPeer) {
        self.seen_this_cycle[peer.index()] = true;
    }

    /// The check of the cycle's read step: note who was heard, then trip once a watched peer
    /// has been silent for the timeout, or recover when none is.
    pub fn check(&mut self, cycle: u64) -> WatchdogEvent {
        for (last, seen) in self.last_seen.iter_mut().zip(&mut self.seen_this_cycle) {
            if std::mem::take(seen) {
                *last = Some(cycle);
            }
        }
        let timeout = self.report.timeout_cycles;
        let silent = (0..3).any(|p| self.expected[p] && self.last_seen[p].is_some_and(|last| cycle - last >= timeout));
        let r = &mut self.report;
        match (r.tripped, silent) {
            (true, false) => {
                r.tripped = false;
                r.recoveries += 1;
                WatchdogEvent::Recovered
            }
            (false, true) => {
                r.tripped = true;
                r.trips += 1;
                r.first_trip_cycle.get_or_insert(cycle);
                WatchdogEvent::Tripped(r.safe_action)
            }
            _ => WatchdogEvent::Quiet,
        }
    }

    /// Tripped now.
    pub fn tripped(&self) -> bool {
        self.report.tripped
    }

    /// A hold or neutral safe state holds: the boards' demands wait for the recovery.
    pub fn holds_boards(&self) -> bool {
        self.report.tripped && self.report.safe_action != SafeAction::ZeroTorque
    }

    /// The zero-torque safe state holds: the drives are off.
    pub fn torque_off(&self) -> bool {
        self.report.tripped && self.report.safe_action == SafeAction::ZeroTorque
    }

    /// What it did so far.
    pub fn report(&self) -> WatchdogReport {
        self.report
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn watchdog(cut_points: [CutPoint; 2]) -> Watchdog {
        let config = WatchdogConfig { command_timeout_s: 0.0035, safe_action: SafeAction::Hold };
        Watchdog::new(&config, 0.001, cut_points)
    }

    /// 3.5 ms at 1 ms is 4 cycles: armed by the first command, tripped on the 4th silent
    /// cycle, recovered on the next command; a peer the cut points do not need is ignored.
    #[test]
    fn trips_after_the_timeout_of_silence_and_recovers_on_the_next_command() {
        let mut w = watchdog([CutPoint::FlightComputer, CutPoint::FlightComputer]);
        assert_eq!(w.report().timeout_cycles, 4);
        assert_eq!(w.check(0), WatchdogEvent::Quiet, "not armed before the first command");
        w.saw(WatchedPeer::FlightComputer);
        assert_eq!(w.check(1), WatchdogEvent::Quiet);
        for cycle in 2..5 {
            w.saw(WatchedPeer::Board(0)); // not watched: no board cut point
            assert_eq!(w.check(cycle), WatchdogEvent::Quiet, "cycle {cycle}");
        }
        assert_eq!(w.check(5), WatchdogEvent::Tripped(SafeAction::Hold));
        assert!(w.tripped() && w.holds_boards() && !w.torque_off());
        assert_eq!(w.check(6), WatchdogEvent::Quiet, "trips once");
        w.saw(WatchedPeer::FlightComputer);
        assert_eq!(w.check(7), WatchdogEvent::Recovered);
        let r = w.report();
        assert_eq!((r.trips, r.recoveries, r.tripped, r.first_trip_cycle), (1, 1, false, Some(5)));
    }

    #[test]
    fn a_board_at_its_cut_point_is_watched_and_the_flight_computer_is_not_when_no_axis_needs_it() {
        let mut w = watchdog([CutPoint::EmaController, CutPoint::DriveVoltage]);
        w.saw(WatchedPeer::Board(1));
        w.check(0);
        for cycle in 1..4 {
            w.saw(WatchedPeer::FlightComputer);
            assert_eq!(w.check(cycle), WatchdogEvent::Quiet);
        }
        assert_eq!(w.check(4), WatchdogEvent::Tripped(SafeAction::Hold), "board 1 silent since cycle 0");
    }
}
