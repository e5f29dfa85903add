//! A mapping resolved against its DBC: every name must exist, every E2E layout must fit its
//! message, every rate must be a whole number of loop periods; what is left is indices.

use can_protocol::{Crc8, Crc8Params, DataIdMode, Database, E2eLayout, E2eReceiver, E2eSender};

use super::file::{DataIdModeConfig, E2eConfig, E2eProfile, MappingFile};
use super::{
    MappedProtocol, RxMessage, RxSignal, TxMessage, TxSignal, TxValue, CURRENT, SINK_GROUPS, SINK_NAMES, TORQUE,
    VOLTAGE_ABC, VOLTAGE_DQ,
};
use crate::config::ConfigError;
use crate::protocol::RxCounters;
use crate::signals::{self, SignalRef};

/// Where a mapping error is: `file`, `key`.
struct Place<'a> {
    file: &'a str,
}

impl Place<'_> {
    fn error(&self, key: String, reason: impl Into<String>) -> ConfigError {
        ConfigError::Key { file: self.file.to_string(), key, reason: reason.into() }
    }
}

/// The largest scale and offset magnitude of a mapped signal, and the smallest scale's.
const MAX_SCALE: f64 = 1e9;
const MIN_SCALE: f64 = 1e-9;

/// A unit change: finite, not 0, within 1e-9..=1e9 in magnitude (the schema's ±1e9 is the
/// range; the magnitude's lower bound keeps `1/scale` finite), the offset within ±1e9.
fn check_scale(place: &Place, key: &str, scale: f64, offset: f64) -> Result<(), ConfigError> {
    if !(scale.is_finite() && scale != 0.0) {
        return Err(place.error(format!("{key}.scale"), format!("must be a finite, non-zero number, got {scale}")));
    }
    if !(MIN_SCALE..=MAX_SCALE).contains(&scale.abs()) {
        return Err(place.error(
            format!("{key}.scale"),
            format!("must be {MIN_SCALE:e} to {MAX_SCALE:e} in magnitude, got {scale}"),
        ));
    }
    if !(offset.is_finite() && offset.abs() <= MAX_SCALE) {
        let reason = format!("must be finite, at most {MAX_SCALE:e} in magnitude, got {offset}");
        return Err(place.error(format!("{key}.offset"), reason));
    }
    Ok(())
}

/// What a mapping needs of the rest of the configuration.
#[derive(Clone, Copy, Debug)]
pub struct MappingContext<'a> {
    /// Loop period, s.
    pub period_s: f64,
    /// `[bus] max_counter_jump`, the default for received E2E messages.
    pub max_counter_jump: u16,
    /// The mechanics is a vehicle (vehicle quantities exist).
    pub has_vehicle: bool,
    /// Each actuator's motor torque constant `1.5·p·ψ_m`, N·m/A (motors with windings only):
    /// it turns a board's q-axis current demand into the torque demand the drive tracks.
    pub torque_constants_n_m_per_a: [Option<f64>; 2],
    /// The mapping file's name, for errors.
    pub file: &'a str,
}

impl MappedProtocol {
    /// Resolve `mapping` against `db`: every name must exist, every E2E layout must fit
    /// its message, and every rate must be a whole number of loop periods. With a mapping
    /// the DBC's own `Counter`/`CRC` convention does not apply: a message is protected
    /// exactly when its mapping entry has an `e2e` table.
    pub fn new(mut db: Database, mapping: &MappingFile, ctx: MappingContext) -> Result<MappedProtocol, ConfigError> {
        let place = Place { file: ctx.file };
        for m in &mut db.messages {
            m.e2e = None;
        }
        let mut used = vec![None::<String>; db.messages.len()];
        let mut claim = |db: &Database, key: String, name: &str| -> Result<usize, ConfigError> {
            let index = db.message_index(name).ok_or_else(|| {
                let reason = match db.skipped.iter().find(|s| s.name == name) {
                    Some(s) => format!("the DBC's message `{name}` cannot be used: {}", s.reason),
                    None => format!("the DBC has no message `{name}`"),
                };
                place.error(format!("{key}.message"), reason)
            })?;
            if let Some(first) = &used[index] {
                return Err(place.error(format!("{key}.message"), format!("`{name}` is already mapped at {first}")));
            }
            used[index] = Some(key);
            Ok(index)
        };
        let mut rx = Vec::with_capacity(mapping.rx.len());
        let mut rx_of_message = vec![None; db.messages.len()];
        for (n, r) in mapping.rx.iter().enumerate() {
            let key = format!("rx[{n}]");
            let index = claim(&db, key.clone(), &r.message)?;
            let e2e = match &r.e2e {
                None => None,
                Some(e) => {
                    db.messages[index].e2e = Some(resolve_e2e(&db, index, e, &place, &key)?);
                    Some(E2eReceiver::new(e.max_counter_jump.unwrap_or(ctx.max_counter_jump)))
                }
            };
            let m = &db.messages[index];
            let signal = |k: String, name: &str| {
                m.signal_index(name)
                    .ok_or_else(|| place.error(k, format!("message `{}` has no signal `{name}`", m.name)))
            };
            let mut drives = [false; SINK_NAMES.len()];
            let mut signals = Vec::with_capacity(r.signals.len());
            for (j, s) in r.signals.iter().enumerate() {
                let skey = format!("{key}.signals[{j}]");
                let sink = SINK_NAMES.iter().position(|n| *n == s.to).ok_or_else(|| {
                    place.error(
                        format!("{skey}.to"),
                        format!("unknown input `{}`; known: {}", s.to, SINK_NAMES.join(", ")),
                    )
                })?;
                if super::is_vehicle_sink(sink) && !ctx.has_vehicle {
                    return Err(place.error(format!("{skey}.to"), format!("`{}` needs a [vehicle]", s.to)));
                }
                if std::mem::replace(&mut drives[sink], true) {
                    return Err(
                        place.error(format!("{skey}.to"), format!("`{}` is driven twice by this message", s.to))
                    );
                }
                check_scale(&place, &skey, s.scale, s.offset)?;
                signals.push(RxSignal {
                    signal: signal(format!("{skey}.signal"), &s.signal)?,
                    sink,
                    scale: s.scale,
                    offset: s.offset,
                });
            }
            for group in SINK_GROUPS {
                let have = group.iter().find(|&&s| drives[s]);
                let lack = group.iter().find(|&&s| !drives[s]);
                if let (Some(&have), Some(&lack)) = (have, lack) {
                    return Err(place.error(
                        format!("{key}.signals"),
                        format!("`{}` needs `{}` in the same message", SINK_NAMES[have], SINK_NAMES[lack]),
                    ));
                }
            }
            for k in 0..2 {
                if drives[VOLTAGE_DQ[k][0]] && drives[VOLTAGE_ABC[k][0]] {
                    return Err(
                        place.error(format!("{key}.signals"), format!("ema{} gets both dq and phase voltages", k + 1))
                    );
                }
                if drives[CURRENT[k]] && drives[TORQUE[k]] {
                    return Err(place.error(
                        format!("{key}.signals"),
                        format!("ema{} gets both a torque and a current demand", k + 1),
                    ));
                }
                if drives[CURRENT[k]] && ctx.torque_constants_n_m_per_a[k].is_none() {
                    return Err(place.error(
                        format!("{key}.signals"),
                        format!(
                            "ema{}.current_demand_a needs a motor with windings (motor.level 2 or 3): its torque \
                             constant 1.5·p·ψ_m turns the current into the torque demand",
                            k + 1
                        ),
                    ));
                }
            }
            let sync_counter = match (&r.sync_counter, r.sync) {
                (Some(name), true) => Some(signal(format!("{key}.sync_counter"), name)?),
                (Some(_), false) => {
                    return Err(place.error(format!("{key}.sync_counter"), "only a `sync = true` message has one"))
                }
                (None, _) => None,
            };
            if !r.sync && signals.is_empty() {
                return Err(
                    place.error(format!("{key}.signals"), "a received message must drive an input or be a sync")
                );
            }
            rx_of_message[index] = Some(rx.len());
            rx.push(RxMessage { index, e2e, sync: r.sync, sync_counter, last_sync_counter: None, signals, drives });
        }
        let mut tx = Vec::with_capacity(mapping.tx.len());
        let mut slow_messages = 0u64;
        for (n, t) in mapping.tx.iter().enumerate() {
            let key = format!("tx[{n}]");
            let index = claim(&db, key.clone(), &t.message)?;
            let e2e = match &t.e2e {
                None => None,
                Some(e) => {
                    if e.max_counter_jump.is_some() {
                        return Err(
                            place.error(format!("{key}.e2e.max_counter_jump"), "applies to received messages only")
                        );
                    }
                    db.messages[index].e2e = Some(resolve_e2e(&db, index, e, &place, &key)?);
                    Some(E2eSender::default())
                }
            };
            let m = &db.messages[index];
            let period_ms = match t.period_ms {
                Some(ms) => ms,
                None => f64::from(m.cycle_time_ms.unwrap_or(0)),
            };
            let every_cycles = if period_ms == 0.0 && t.period_ms.is_none() {
                1
            } else {
                let cycles = period_ms * 1e-3 / ctx.period_s;
                if !(cycles.is_finite() && cycles >= 1.0 - 1e-9 && (cycles - cycles.round()).abs() < 1e-6) {
                    return Err(place.error(
                        format!("{key}.period_ms"),
                        format!("{period_ms} ms is not a whole number of loop periods ({} ms)", ctx.period_s * 1e3),
                    ));
                }
                cycles.round() as u64
            };
            // Slower messages are spread over the cycles so that they do not all go out in one.
            let phase = if every_cycles > 1 {
                slow_messages += 1;
                (slow_messages - 1) % every_cycles
            } else {
                0
            };
            let mut signals = Vec::with_capacity(t.signals.len());
            let mut seen = vec![false; m.signals.len()];
            for (j, s) in t.signals.iter().enumerate() {
                let skey = format!("{key}.signals[{j}]");
                let signal = m.signal_index(&s.signal).ok_or_else(|| {
                    place.error(format!("{skey}.signal"), format!("message `{}` has no signal `{}`", m.name, s.signal))
                })?;
                let e2e_owned = m.e2e.is_some_and(|e| {
                    signal == e.counter_signal || signal == e.crc_signal || Some(signal) == e.data_id_nibble_signal
                });
                if e2e_owned {
                    return Err(place
                        .error(format!("{skey}.signal"), format!("`{}` is written by the E2E protection", s.signal)));
                }
                if std::mem::replace(&mut seen[signal], true) {
                    return Err(place.error(format!("{skey}.signal"), format!("`{}` is mapped twice", s.signal)));
                }
                let value = match (&s.from, s.constant) {
                    (Some(name), None) => {
                        let source = SignalRef::find(name).ok_or_else(|| {
                            place.error(
                                format!("{skey}.from"),
                                format!("unknown quantity `{name}`; known: {}", signals::names().join(", ")),
                            )
                        })?;
                        if source.needs_vehicle() && !ctx.has_vehicle {
                            return Err(place.error(format!("{skey}.from"), format!("`{name}` needs a [vehicle]")));
                        }
                        TxValue::Source(source)
                    }
                    (None, Some(c)) if c.is_finite() => TxValue::Constant(c),
                    (None, Some(c)) => {
                        return Err(place.error(format!("{skey}.constant"), format!("must be finite, got {c}")))
                    }
                    _ => return Err(place.error(skey, "give exactly one of `from` and `constant`")),
                };
                check_scale(&place, &skey, s.scale, s.offset)?;
                if s.wrap && m.signals[signal].value_type != can_protocol::ValueType::Integer {
                    return Err(
                        place.error(format!("{skey}.wrap"), "wraps an integer signal's raw value; this is a float")
                    );
                }
                signals.push(TxSignal { signal, value, scale: s.scale, offset: s.offset, wrap: s.wrap });
            }
            tx.push(TxMessage { index, e2e, every_cycles, phase, signals });
        }
        let torque_constants_n_m_per_a = ctx.torque_constants_n_m_per_a.map(|kt| kt.unwrap_or(0.0));
        Ok(MappedProtocol {
            db,
            rx,
            tx,
            rx_of_message,
            torque_constants_n_m_per_a,
            counters: RxCounters::default(),
            tx_clamped: 0,
        })
    }
}

/// The E2E definition an `e2e = { ... }` entry gives message `index`.
fn resolve_e2e(
    db: &Database,
    index: usize,
    e: &E2eConfig,
    place: &Place,
    key: &str,
) -> Result<can_protocol::E2eDef, ConfigError> {
    let m = &db.messages[index];
    let (crc, modulus) = match e.profile {
        E2eProfile::TvcBench => (Crc8::SAE_J1850.params(), None),
        E2eProfile::AutosarP1 => (Crc8::AUTOSAR_P1.params(), Some(15)),
    };
    let params = Crc8Params {
        polynomial: e.polynomial.unwrap_or(crc.polynomial),
        init: e.init.unwrap_or(crc.init),
        xor_out: e.xor_out.unwrap_or(crc.xor_out),
    };
    let layout = E2eLayout {
        counter: &e.counter,
        crc: &e.crc,
        // Default: the identifier's low 16 bits; truncation intended.
        data_id: e.data_id.unwrap_or(m.id.raw() as u16),
        data_id_mode: match e.data_id_mode.unwrap_or(DataIdModeConfig::Both) {
            DataIdModeConfig::Both => DataIdMode::Both,
            DataIdModeConfig::Alternating => DataIdMode::Alternating,
            DataIdModeConfig::Low => DataIdMode::Low,
            DataIdModeConfig::Nibble => DataIdMode::Nibble,
        },
        data_id_nibble: e.data_id_nibble.as_deref(),
        counter_modulus: e.counter_modulus.or(modulus),
        crc_algorithm: Crc8::new(params),
    };
    layout.resolve(m).map_err(|reason| place.error(format!("{key}.e2e"), format!("message `{}`: {reason}", m.name)))
}
