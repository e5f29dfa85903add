//! `report.html`: one self-contained page (inline SVG plots, inline CSS, no scripts,
//! nothing fetched) of a run directory and its figures.

use std::fmt::Write as _;

use crate::figures::ns_to_us;
use crate::plot::{self, Chart, HistLine, Legend, Line, Style, YAxis, ORANGE, PALETTE};
use crate::read::{RunDir, Series, SignalPlot};
use crate::schema::{FiguresUs, ReportSummary, RtRecord};
use crate::{ReportError, MAX_POINTS_PER_SERIES};

/// Every plot of the page, px.
const PLOT_SIZE: (u32, u32) = (900, 340);

/// A cyclictest-style histogram: latency in µs on x, count on a log y axis.
fn histogram_svg(title: &str, x_desc: &str, lines: &[HistLine], floor_bin_us: f64) -> Result<String, ReportError> {
    let chart = plot::histogram_chart(title, x_desc, lines, floor_bin_us);
    Ok(plot::svg(PLOT_SIZE, None, &Style::REPORT, &[chart])?)
}

/// A time series plot of a few signals against model time.
fn series_svg(plot: &SignalPlot, series: &[Series]) -> Result<String, ReportError> {
    let lines: Vec<Line> = series
        .iter()
        .enumerate()
        .map(|(i, s)| Line { label: s.name.clone(), color: PALETTE[i % PALETTE.len()], points: s.points.clone() })
        .collect();
    let ((t0, mut t1), (y0, y1)) = plot::extent(&lines);
    if t1 <= t0 {
        t1 = t0 + 1.0;
    }
    let pad = if y1 > y0 { (y1 - y0) * 0.05 } else { 1.0 };
    let chart = Chart {
        caption: plot.title.to_string(),
        x_desc: "model time, s".to_string(),
        y_desc: plot.unit.to_string(),
        x: (t0, t1),
        y: YAxis::Linear(y0 - pad, y1 + pad),
        lines,
        legend: Legend::UpperRight,
    };
    Ok(plot::svg(PLOT_SIZE, None, &Style { y_label_area: 70, ..Style::REPORT }, &[chart])?)
}

fn json_text(value: &serde_json::Value) -> String {
    match value {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Escape text for HTML content and attribute values.
pub fn html_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

const CSS: &str = "body{font-family:system-ui,sans-serif;margin:0 auto;max-width:960px;padding:16px;color:#222}\
h1{margin:0 0 4px}h2{border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:32px}\
.sub{color:#555;margin:0 0 12px}.cards{display:flex;flex-wrap:wrap;gap:8px}\
.card{border:1px solid #ccc;border-radius:6px;padding:8px 12px;min-width:130px}\
.card b{display:block;font-size:1.3em}.card span{color:#555;font-size:.85em}.bad{border-color:#c00;background:#fee}\
.warn{border:2px solid #c00;background:#fee;border-radius:6px;padding:8px 16px;margin:16px 0}\
.warn h2{margin:4px 0;border:none;color:#a00}table{border-collapse:collapse;margin:8px 0}\
td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}td:first-child,th:first-child{text-align:left}\
.kv td{text-align:left}td.none{text-align:center;color:#777}.plot{margin:12px 0}.plot svg{max-width:100%;height:auto}\
.note{border:1px dashed #999;color:#555;padding:24px;text-align:center;margin:12px 0}\
pre{background:#f6f6f6;border:1px solid #ddd;padding:8px;overflow:auto;font-size:.85em}";

fn us(ns: f64) -> String {
    format!("{:.1}", ns / 1e3)
}

fn card(out: &mut String, label: &str, value: &str, bad: bool) {
    let class = if bad { "card bad" } else { "card" };
    let _ =
        write!(out, "<div class=\"{class}\"><b>{}</b><span>{}</span></div>", html_escape(value), html_escape(label));
}

fn figures_row(out: &mut String, label: &str, f: &FiguresUs) {
    let _ = write!(out, "<tr><td>{}</td><td>{}</td>", html_escape(label), f.count);
    if f.count == 0 {
        out.push_str("<td colspan=\"6\" class=\"none\">no samples</td></tr>\n");
        return;
    }
    for v in [f.min, f.avg, f.p50, f.p99, f.p999, f.max] {
        let _ = write!(out, "<td>{v:.1}</td>");
    }
    out.push_str("</tr>\n");
}

fn plot_block(out: &mut String, svg: &str) {
    out.push_str("<div class=\"plot\">");
    out.push_str(svg);
    out.push_str("</div>\n");
}

fn note(out: &mut String, title: &str, text: &str) {
    let _ = writeln!(out, "<div class=\"note\"><b>{}</b>: {}</div>", html_escape(title), html_escape(text));
}

fn rt_obtained_text(rt: &RtRecord) -> String {
    let o = &rt.obtained;
    let mut s = if o.policy == "SCHED_OTHER" { o.policy.clone() } else { format!("{} {}", o.policy, o.priority) };
    if let Some(cpu) = o.cpu {
        let _ = write!(s, ", CPU {cpu}");
    }
    if o.memory_locked {
        s.push_str(", memory locked");
    }
    s
}

pub(crate) fn render_html(summary: &ReportSummary, run: &RunDir) -> Result<String, ReportError> {
    let t = &summary.timing;
    let mut h = String::new();
    let title = format!("tvc-hil run report: {}", summary.run_dir);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{CSS}</style></head><body>\n",
        html_escape(&title)
    );
    let _ = writeln!(h, "<header><h1>tvc-hil run report</h1>");
    let _ = writeln!(
        h,
        "<p class=\"sub\">{} · {} clock · bus {} · period {} ms · {} cycles · stopped: {}</p>",
        html_escape(&summary.run_dir),
        html_escape(&summary.clock),
        html_escape(summary.bus.as_deref().unwrap_or("unknown")),
        summary.period_s * 1e3,
        summary.cycles,
        html_escape(summary.stop_reason.as_deref().unwrap_or("unknown"))
    );
    h.push_str("<div class=\"cards\">");
    let w = &t.wake_latency_ns;
    card(&mut h, "wake-up latency p99, µs", &if w.count > 0 { us(w.p99 as f64) } else { "n/a".into() }, false);
    card(&mut h, "wake-up latency max, µs", &if w.count > 0 { us(w.max as f64) } else { "n/a".into() }, false);
    if let Some(c) = &summary.comparison {
        card(&mut h, "cyclictest p99, µs", &format!("{:.0}", c.cyclictest_latency_us.p99), false);
        card(&mut h, "loop p99 / cyclictest p99", &c.p99_ratio.map_or("n/a".into(), |r| format!("{r:.2}")), false);
    }
    card(&mut h, "compute p99.9, % of period", &format!("{:.1}", t.compute_p999_of_period * 100.0), false);
    card(&mut h, "overruns", &t.overruns.to_string(), t.overruns > 0);
    card(&mut h, "log samples dropped", &summary.log_dropped.to_string(), summary.log_dropped > 0);
    match &summary.rt {
        Some(rt) => card(&mut h, "scheduling obtained", &rt_obtained_text(rt), !rt.warnings.is_empty()),
        None => card(&mut h, "scheduling obtained", "not recorded", false),
    }
    h.push_str("</div></header>\n");

    if !summary.warnings.is_empty() {
        h.push_str("<section class=\"warn\"><h2>Warnings</h2><ul>\n");
        for warning in &summary.warnings {
            let _ = writeln!(h, "<li>{}</li>", html_escape(warning));
        }
        h.push_str("</ul></section>\n");
    }

    h.push_str("<section><h2>Latency histograms</h2>\n");
    let stepped = summary.clock == "stepped";
    let hist = &run.histograms;
    let ct_ns: Vec<(u64, u64)> = match &run.cyclictest {
        Some(c) if c.available => c.histogram_us.iter().map(|&(us, n)| (us.saturating_mul(1000), n)).collect(),
        _ => Vec::new(),
    };
    if w.count == 0 {
        let why = if stepped {
            "no samples (stepped clock: the loop waits for SYNC frames, not for deadlines)"
        } else {
            "no samples"
        };
        note(&mut h, "Wake-up latency", why);
    } else {
        let mut lines = vec![HistLine {
            label: format!("tvc-hil loop ({} samples)", w.count),
            color: PALETTE[0],
            buckets: &hist.wake_latency_ns,
        }];
        if let Some(c) = run.cyclictest.as_ref().filter(|c| c.available) {
            let count = c.latency_us.map_or(0, |l| l.count);
            lines.push(HistLine {
                label: format!("cyclictest ({count} samples, {} past its range)", c.overflows),
                color: ORANGE,
                buckets: &ct_ns,
            });
        }
        // 1 µs bins at least: cyclictest's own resolution, so the two lines compare.
        plot_block(&mut h, &histogram_svg("Wake-up latency", "latency, µs", &lines, 1.0)?);
    }
    for (title, x_desc, buckets, f, empty) in [
        ("Compute time per cycle", "compute time, µs", &hist.compute_ns, &t.compute_ns, "no samples (no cycle ran)"),
        (
            "RX-to-TX latency",
            "latency, µs",
            &hist.rx_to_tx_ns,
            &t.rx_to_tx_ns,
            "no samples (no command frame was answered)",
        ),
    ] {
        if f.count == 0 {
            note(&mut h, title, empty);
        } else {
            let line = HistLine { label: format!("{} samples", f.count), color: PALETTE[0], buckets };
            plot_block(&mut h, &histogram_svg(title, x_desc, &[line], 0.0)?);
        }
    }
    h.push_str("</section>\n");

    h.push_str("<section><h2>Percentiles</h2>\n<table><tr><th>µs</th><th>count</th><th>min</th><th>avg</th><th>p50</th><th>p99</th><th>p99.9</th><th>max</th></tr>\n");
    figures_row(&mut h, "wake-up latency", &ns_to_us(&t.wake_latency_ns));
    if let Some(c) = &summary.comparison {
        figures_row(&mut h, "cyclictest latency", &c.cyclictest_latency_us);
    }
    figures_row(&mut h, "compute time", &ns_to_us(&t.compute_ns));
    figures_row(&mut h, "RX-to-TX latency", &ns_to_us(&t.rx_to_tx_ns));
    for (name, f) in &t.inter_arrival_ns {
        figures_row(&mut h, &format!("{name} inter-arrival"), &ns_to_us(f));
    }
    h.push_str("</table>\n");
    let _ = writeln!(
        h,
        "<p>Overruns: {} ({} deadlines skipped); policy: {}; last cause: {}.</p>",
        t.overruns,
        t.skipped_cycles,
        html_escape(t.overrun_policy.as_deref().unwrap_or("unknown")),
        html_escape(t.last_overrun_cause.as_deref().unwrap_or("none"))
    );
    h.push_str("</section>\n");

    h.push_str("<section><h2>Signals</h2>\n");
    match &run.signals {
        None => h.push_str("<p class=\"note\">No signals: a latency run has no models (the loop cycles idle).</p>\n"),
        Some(signals) => {
            for (plot, series) in &signals.plots {
                if signals.rows == 0 {
                    note(&mut h, plot.title, "signals.csv has no rows");
                } else if series.is_empty() {
                    note(
                        &mut h,
                        plot.title,
                        &format!("signals.csv has none of the columns {}", plot.columns.join(", ")),
                    );
                } else if series.iter().all(|s| s.points.is_empty()) {
                    note(&mut h, plot.title, &format!("no finite values in {}", plot.columns.join(", ")));
                } else {
                    plot_block(&mut h, &series_svg(plot, series)?);
                }
            }
            let _ = writeln!(
                h,
                "<p>{} rows in signals.csv, at most {MAX_POINTS_PER_SERIES} points per line drawn (each bucket's min and max).</p>",
                signals.rows
            );
        }
    }
    h.push_str("</section>\n");

    h.push_str("<section><h2>Real time and machine</h2>\n<table class=\"kv\">\n");
    let row = |h: &mut String, k: &str, v: &str| {
        let _ = writeln!(h, "<tr><td>{}</td><td>{}</td></tr>", html_escape(k), html_escape(v));
    };
    match &summary.rt {
        Some(rt) => {
            let r = &rt.requested;
            let asked = format!(
                "{}, CPU {}, lock memory {}, busy-wait {} µs",
                r.priority.map_or("normal priority".into(), |p| format!("SCHED_FIFO {p}")),
                r.cpu.map_or("any".into(), |c| c.to_string()),
                if r.lock_memory { "yes" } else { "no" },
                r.busy_wait_us
            );
            row(&mut h, "asked", &asked);
            row(&mut h, "obtained", &rt_obtained_text(rt));
            row(&mut h, "stack prefaulted", &format!("{} bytes", rt.obtained.stack_prefaulted_bytes));
        }
        None => row(&mut h, "real-time setup", "not recorded in summary.json"),
    }
    match &summary.machine {
        Some(m) => {
            row(&mut h, "kernel", &format!("{} {}", m.kernel_release, m.kernel_version));
            row(&mut h, "PREEMPT_RT", if m.preempt_rt { "yes" } else { "no" });
            row(&mut h, "CPU", &format!("{} ({} online)", m.cpu_model, m.cpus));
            row(&mut h, "governor", m.governor.as_deref().unwrap_or("none (no cpufreq)"));
            row(&mut h, "host", &m.hostname);
        }
        None => row(&mut h, "machine", "not recorded in summary.json"),
    }
    if let Some(c) = &summary.cyclictest {
        row(&mut h, "cyclictest", &c.command);
        let when = match c.when.as_deref() {
            Some("during") => "during the run, on the loop's CPU one priority above it (the same window and CPU)",
            Some("after") => "right after the run, on the loop's CPU",
            Some("rounds") => "in rounds alternating with the idle loop",
            _ => "not recorded",
        };
        row(&mut h, "cyclictest ran", when);
        if let Some(e) = &c.error {
            row(&mut h, "cyclictest error", e);
        }
    }
    h.push_str("</table></section>\n");

    h.push_str("<section><h2>Bus</h2>\n<table class=\"kv\">\n");
    match &summary.protocol {
        Some(p) => {
            row(&mut h, "DBC", &p.dbc);
            row(&mut h, "mapping", p.mapping.as_deref().unwrap_or("none (the reference protocol's names)"));
        }
        None => row(&mut h, "protocol", "not recorded in summary.json"),
    }
    for (name, value) in &summary.bus_counters {
        row(&mut h, name, &json_text(value));
    }
    h.push_str("</table></section>\n");

    h.push_str("<section><h2>Bench configuration</h2>\n");
    match &run.config {
        Some(text) => {
            let _ = writeln!(h, "<pre>{}</pre>", html_escape(text));
        }
        None => note(&mut h, "config.toml", "not in the run directory"),
    }
    h.push_str("</section>\n</body></html>\n");
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaping() {
        assert_eq!(html_escape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&#39;");
    }
}
