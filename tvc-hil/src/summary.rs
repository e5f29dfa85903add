//! What a finished run reports: the terminal summary, `summary.json` and the files beside it.

use std::path::Path;

use bench::protocol::RxCounters;
use bench::standin::StandinReport;
use bench::system::{LandingStats, Tracking};
use hil_core::rt::RtStatus;
use hil_core::ClockKind;
use hil_core::RunReport;
use report::schema::{
    LandingRecord, LogRecord, ProtocolRecord, RtRecord, RxRecord, Summary, SummaryTiming, TxRecord, VehicleRecord,
};
use vehicle_loop::vehicle::{Vehicle, VehicleOutputs};

use crate::error::AppError;
use crate::plan::RunPlan;

pub(crate) fn write_file(path: &Path, text: &str) -> Result<(), AppError> {
    std::fs::write(path, text).map_err(|e| AppError::Output(format!("cannot write {}: {e}", path.display())))
}

/// Write a value as pretty JSON.
pub(crate) fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), AppError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| AppError::Output(e.to_string()))?;
    write_file(path, &(text + "\n"))
}

/// Write `dir/summary.json`, its keys in alphabetical order at every level (as it always
/// was: the file is compared and diffed by people and tools).
pub(crate) fn write_summary(dir: &Path, summary: &Summary) -> Result<(), AppError> {
    let value = serde_json::to_value(summary).map_err(|e| AppError::Output(e.to_string()))?;
    write_json(&dir.join("summary.json"), &value)
}

/// Make a run directory's report.
pub(crate) fn write_report(dir: &Path) -> Result<report::ReportOutput, AppError> {
    Ok(report::write_report(dir)?)
}

pub(crate) fn us(ns: f64) -> String {
    format!("{:.1}", ns / 1000.0)
}

/// Everything a finished run reports, for the terminal summary and `summary.json`.
pub(crate) struct RunOutcome {
    pub(crate) report: RunReport,
    pub(crate) rt: RtStatus,
    pub(crate) tracking: Tracking,
    pub(crate) rx: RxCounters,
    pub(crate) tx_clamped: u64,
    pub(crate) standin: Option<StandinReport>,
    /// The vehicle's state at the end of the run, when there is a vehicle.
    pub(crate) vehicle: Option<VehicleRecord>,
    /// What the command watchdog did, when configured.
    pub(crate) watchdog: Option<bench::watchdog::WatchdogReport>,
    /// What each fault of the scenario did, when there is one.
    pub(crate) faults: Option<Vec<bench::faults::FaultReport>>,
}

/// The landing part of the vehicle record: what the run gathered and the end state (a vehicle
/// with legs or a ground only).
fn landing_record(o: &VehicleOutputs, stats: &LandingStats) -> Option<LandingRecord> {
    let l = &o.landing;
    if !(l.has_ground || l.leg_count > 0) {
        return None;
    }
    let legs = &l.legs[..l.leg_count];
    Some(LandingRecord {
        touchdown: l.touchdown,
        touchdown_time_s: l.touchdown.then_some(l.touchdown_time_s),
        touchdown_vertical_velocity_m_s: stats.touchdown_vertical_velocity_m_s,
        legs: l.leg_count,
        legs_latched: legs.iter().filter(|g| g.latched).count(),
        legs_in_contact: legs.iter().filter(|g| g.contact).count(),
        contacts_touching: l.contacts_touching,
        max_tip_load_n: stats.max_tip_load_n,
        final_tip_load_n: legs.iter().map(|g| g.load_n).collect(),
        final_height_above_ground_m: l.height_above_ground_m,
        final_clearance_m: l.clearance_m,
        engine_on: l.engine_on,
        throttle_target: l.throttle_target,
        rcs_propellant_kg: l.rcs_propellant_kg,
        throttle_clamped: stats.throttle_clamped,
    })
}

/// The vehicle at the end of a run: mass properties, the navigation truth and the landing.
pub(crate) fn vehicle_record(v: &Vehicle, landing: &LandingStats) -> VehicleRecord {
    let p = v.mass_properties();
    let o = v.outputs();
    let i = p.inertia_com_s;
    VehicleRecord {
        mode: report::schema::name_of(&v.mode()).unwrap_or_default(),
        time_s: v.time_s(),
        mass_kg: p.mass_kg,
        com_structure_m: [p.com_s_m[0], p.com_s_m[1], p.com_s_m[2]],
        inertia_com_structure_kg_m2: [0, 1, 2].map(|r| [i[(r, 0)], i[(r, 1)], i[(r, 2)]]),
        propellant_kg: o.propellant_kg,
        thrust_n: o.thrust_n,
        position_world_m: o.position_w_m,
        velocity_world_m_s: o.velocity_w_m_s,
        attitude_wb: o.attitude_wb,
        rate_body_rad_s: o.rate_b_rad_s,
        stand_force_body_n: o.stand_force_b_n,
        stand_moment_body_n_m: o.stand_moment_b_n_m,
        landing: landing_record(&o, landing),
    }
}

pub(crate) fn print_summary(plan: &RunPlan, outcome: &RunOutcome) {
    let RunOutcome { report: r, rt, tracking: t, rx, tx_clamped, standin, vehicle: _, watchdog, faults } = outcome;
    let period = plan.config.loop_.period_s;
    println!(
        "run: {} cycles ({:.3} s model time) on {}, {} clock, period {} ms, {} substeps{}; stopped: {:?}",
        r.cycles,
        r.cycles as f64 * period,
        plan.iface,
        plan.clock.name(),
        period * 1e3,
        plan.config.loop_.substeps,
        match plan.config.loop_.electrical_substeps {
            1 => String::new(),
            n => format!(" x {n} electrical steps"),
        },
        r.stop_reason
    );
    println!(
        "rx: {} frames, {} commands accepted, {} bad CRC, {} bad counter, {} unknown id, {} bad DLC, {} SYNC ({} gaps), {} discarded, {} errors",
        rx.frames, rx.cmd_accepted, rx.bad_crc, rx.bad_counter, rx.unknown_id, rx.bad_dlc, rx.sync, rx.sync_gaps, r.bus.rx_discarded, r.bus.rx_errors
    );
    if r.bus.rx_kernel_drops > 0 {
        println!("rx: {} frames dropped by the kernel (the socket's receive queue was full)", r.bus.rx_kernel_drops);
    }
    let c = r.bus.controller;
    if c.error_frames > 0 || r.bus.bus_reopened > 0 {
        println!(
            "bus: {} controller error frames, {} bus-off, {} restarts, {} reopened (interface re-created)",
            c.error_frames, c.bus_off, c.restarted, r.bus.bus_reopened
        );
    }
    println!(
        "tx: {} frames, {} queue full, {} errors, {} over the per-cycle queue, {} values clamped to the DBC range",
        r.bus.tx_frames, r.bus.tx_queue_full, r.bus.tx_errors, r.bus.tx_overflow, tx_clamped
    );
    println!(
        "tracking: pitch error rms {:.4} deg, max {:.4} deg; yaw error rms {:.4} deg, max {:.4} deg",
        t.pitch_rms_deg, t.pitch_max_deg, t.yaw_rms_deg, t.yaw_max_deg
    );
    // min/avg/p99/max in µs, the shape of every timing line.
    let figures = |p: &hil_core::Percentiles| {
        format!("{}/{}/{}/{}", us(p.min as f64), us(p.avg), us(p.p99 as f64), us(p.max as f64))
    };
    if r.timing.wake_latency_ns.count > 0 {
        println!("timing: wake-up latency min/avg/p99/max = {} us", figures(&r.timing.wake_latency_ns));
    }
    println!(
        "timing: compute min/avg/p99/max = {} us; overruns {} ({} deadlines skipped, policy {})",
        figures(&r.timing.compute_ns),
        r.timing.overruns,
        r.timing.skipped_cycles,
        r.overrun_policy
    );
    let l = &r.timing.rx_to_tx_ns;
    if l.count > 0 {
        println!("timing: rx-to-tx latency min/avg/p99/max = {} us over {} commands", figures(l), l.count);
    }
    if plan.clock == ClockKind::Realtime {
        let o = &rt.obtained;
        println!(
            "rt: {} priority {}, cpu {}, memory {}{}",
            o.policy,
            o.priority,
            o.cpu.map_or("not pinned".to_string(), |c| c.to_string()),
            if o.memory_locked { "locked" } else { "not locked" },
            if rt.warnings.is_empty() { String::new() } else { format!(" ({} warnings)", rt.warnings.len()) }
        );
    }
    if let Some(s) = standin {
        println!(
            "stand-in: {} commands sent, {} frames received, {} E2E errors",
            s.commands_sent, s.frames_received, s.e2e_errors
        );
    }
    if r.log_dropped > 0 {
        println!("log: {} records dropped (writer too slow)", r.log_dropped);
    }
    if let Some(w) = watchdog {
        println!(
            "watchdog: {} trips, {} recoveries ({:?} after {} cycles without a valid command){}",
            w.trips,
            w.recoveries,
            w.safe_action,
            w.timeout_cycles,
            if w.tripped { "; tripped at the end" } else { "" }
        );
    }
    for f in faults.iter().flatten() {
        println!(
            "fault {} ({:?}{}): {} activations, {} cycles active{}",
            f.name,
            f.kind,
            f.target.as_deref().map_or(String::new(), |t| format!(" on {t}")),
            f.activations,
            f.active_cycles,
            if f.frames_affected > 0 { format!(", {} frames affected", f.frames_affected) } else { String::new() }
                + &if f.frames_lost > 0 {
                    format!(", {} lost (delay line full)", f.frames_lost)
                } else {
                    String::new()
                }
        );
    }
    if let Some(v) = outcome.vehicle.as_ref() {
        let (p, u) = (v.position_world_m, v.velocity_world_m_s);
        println!(
            "vehicle ({}): mass {:.1} kg, propellant {:.1} kg; position [{:.2}, {:.2}, {:.2}] m, velocity [{:.2}, {:.2}, {:.2}] m/s (world)",
            v.mode, v.mass_kg, v.propellant_kg, p[0], p[1], p[2], u[0], u[1], u[2],
        );
    }
    if let Some(l) = outcome.vehicle.as_ref().and_then(|v| v.landing.as_ref()) {
        println!(
            "vehicle commands: {} accepted, {} E2E errors, {} throttles clamped",
            rx.vehicle_cmd_accepted, rx.vehicle_cmd_e2e_errors, l.throttle_clamped
        );
        let touchdown = match (l.touchdown_time_s, l.touchdown_vertical_velocity_m_s) {
            (Some(t), Some(v)) => format!("touchdown at {t:.3} s at {v:.3} m/s vertical"),
            (Some(t), None) => format!("touchdown at {t:.3} s"),
            _ => "no touchdown".to_string(),
        };
        println!(
            "landing: {touchdown}; {} of {} legs latched, {} in contact; max tip load {:.0} N; height above ground {:.3} m, clearance {:.3} m; engine {}, throttle target {:.3}; RCS propellant {:.3} kg",
            l.legs_latched,
            l.legs,
            l.legs_in_contact,
            l.max_tip_load_n,
            l.final_height_above_ground_m,
            l.final_clearance_m,
            if l.engine_on { "on" } else { "off" },
            l.throttle_target,
            l.rcs_propellant_kg
        );
    }
}

pub(crate) fn write_summary_json(dir: &Path, plan: &RunPlan, outcome: &RunOutcome) -> Result<(), AppError> {
    let RunOutcome { report: r, rt, tracking, rx, tx_clamped, standin, vehicle, watchdog, faults } = outcome;
    let summary = Summary {
        kind: None,
        cycles: r.cycles,
        clock: plan.clock.name().to_string(),
        bus: Some(plan.iface.clone()),
        period_s: plan.config.loop_.period_s,
        rounds: None,
        substeps: plan.config.loop_.substeps,
        stop_reason: report::schema::name_of(&r.stop_reason),
        protocol: Some(ProtocolRecord {
            dbc: plan.dbc_name.clone(),
            mapping: plan.config.bus.mapping.as_ref().map(|p| p.display().to_string()),
        }),
        rx: Some(RxRecord {
            frames: Some(rx.frames),
            cmd_accepted: Some(rx.cmd_accepted),
            bad_crc: Some(rx.bad_crc),
            bad_counter: Some(rx.bad_counter),
            unknown_id: Some(rx.unknown_id),
            bad_dlc: Some(rx.bad_dlc),
            sync: Some(rx.sync),
            sync_gaps: Some(rx.sync_gaps),
            fault_cmds: Some(rx.fault_cmds),
            demand_accepted: Some(rx.demand_accepted),
            vehicle_cmd_accepted: Some(rx.vehicle_cmd_accepted),
            vehicle_cmd_e2e_errors: Some(rx.vehicle_cmd_e2e_errors),
            discarded: Some(r.bus.rx_discarded),
            kernel_drops: Some(r.bus.rx_kernel_drops),
            error_frames: Some(r.bus.controller.error_frames),
            bus_off: Some(r.bus.controller.bus_off),
            bus_restarts: Some(r.bus.controller.restarted),
            bus_reopened: Some(r.bus.bus_reopened),
            errors: Some(r.bus.rx_errors),
        }),
        tx: Some(TxRecord {
            frames: Some(r.bus.tx_frames),
            errors: Some(r.bus.tx_errors),
            queue_full: Some(r.bus.tx_queue_full),
            overflow: Some(r.bus.tx_overflow),
            clamped_values: Some(*tx_clamped),
        }),
        timing: SummaryTiming::from(r),
        rt: Some(RtRecord::from(rt)),
        machine: Some(report::machine::MachineFacts::read()),
        log: LogRecord { dropped: r.log_dropped },
        tracking: Some(*tracking),
        standin: Some(*standin),
        vehicle: Some(vehicle.clone()),
        watchdog: Some(*watchdog),
        faults: Some(faults.clone()),
    };
    write_summary(dir, &summary)
}
