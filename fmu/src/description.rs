//! `modelDescription.xml` (FMI 3.0) from the variable table ([`crate::variables`]); the
//! parameters' start values are the variant's default configuration's.

use std::fmt::Write;

use crate::model::key_f64;
use crate::variables::{variables, Causality, Target, Type, Variant, UNITS};

/// XML-escape `s` for an attribute value.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The model description of `variant`; an error when a parameter's key is not in its
/// default configuration.
pub fn model_description(variant: Variant) -> Result<String, String> {
    let (text, name) = variant.default_config();
    let table = text.parse::<toml::Table>().map_err(|e| format!("{name}: {e}"))?;
    let config = bench::config::BenchConfig::from_toml(text, name).map_err(|e| e.to_string())?;
    let period_s = config.loop_.period_s;
    let vars = variables(variant);
    let mut x = String::new();
    let id = variant.model_identifier();
    let w = &mut x;
    let _ = writeln!(w, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        w,
        r#"<fmiModelDescription fmiVersion="3.0" modelName="{id}" description="{}" instantiationToken="{}" generationTool="tvc-fmu {}" version="{}" variableNamingConvention="structured">"#,
        esc(variant.description()),
        variant.token(),
        env!("CARGO_PKG_VERSION"),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        w,
        r#"  <CoSimulation modelIdentifier="{id}" canHandleVariableCommunicationStepSize="true" fixedInternalStepSize="{period_s}" canBeInstantiatedOnlyOncePerProcess="false" hasEventMode="false" canReturnEarlyAfterIntermediateUpdate="false" canGetAndSetFMUState="false" canSerializeFMUState="false" providesDirectionalDerivatives="false" providesAdjointDerivatives="false"/>"#
    );
    let _ = writeln!(w, "  <UnitDefinitions>");
    for (unit, exps, factor, offset) in UNITS {
        let names = ["kg", "m", "s", "A", "K", "rad"];
        let mut base = String::new();
        for (n, e) in names.iter().zip(exps) {
            if e != 0 {
                let _ = write!(base, r#" {n}="{e}""#);
            }
        }
        if factor != 1.0 {
            let _ = write!(base, r#" factor="{factor:e}""#);
        }
        if offset != 0.0 {
            let _ = write!(base, r#" offset="{offset}""#);
        }
        let _ = writeln!(w, r#"    <Unit name="{}"><BaseUnit{base}/></Unit>"#, esc(unit));
    }
    let _ = writeln!(w, "  </UnitDefinitions>");
    let _ = writeln!(
        w,
        r#"  <DefaultExperiment startTime="0" stopTime="{}" stepSize="{period_s}"/>"#,
        config.loop_.duration_s
    );
    let _ = writeln!(w, "  <ModelVariables>");
    for v in &vars {
        let tag = match v.ty {
            Type::Float64 => "Float64",
            Type::Int32 => "Int32",
            Type::String => "String",
        };
        let (causality, variability) = match v.causality {
            Causality::Independent => ("independent", "continuous"),
            Causality::Parameter => ("parameter", "fixed"),
            Causality::StructuralParameter => ("structuralParameter", "fixed"),
            Causality::Input => ("input", "continuous"),
            Causality::Output => ("output", "continuous"),
        };
        let mut attrs = format!(
            r#"name="{}" valueReference="{}" causality="{causality}" variability="{variability}""#,
            esc(v.name),
            v.vr
        );
        if !v.description.is_empty() {
            let _ = write!(attrs, r#" description="{}""#, esc(v.description));
        }
        if let Some(unit) = v.unit {
            let _ = write!(attrs, r#" unit="{}""#, esc(unit));
        }
        let start = match (v.causality, v.target) {
            (Causality::Parameter | Causality::StructuralParameter, Target::Key(path)) => {
                let value = key_f64(&table, path)
                    .ok_or_else(|| format!("{name}: parameter {} ({}) is not in it", v.name, path.join(".")))?;
                Some(if v.ty == Type::Int32 { format!("{}", value as i32) } else { format!("{value:?}") })
            }
            (Causality::Input, _) => Some("0.0".into()),
            _ => None,
        };
        match (v.ty, start) {
            (Type::String, _) => {
                let _ = writeln!(w, r#"    <String {attrs}><Start value=""/></String>"#);
            }
            (_, Some(start)) => {
                let _ = writeln!(w, r#"    <{tag} {attrs} start="{start}"/>"#);
            }
            (_, None) => {
                let _ = writeln!(w, r#"    <{tag} {attrs}/>"#);
            }
        }
    }
    let _ = writeln!(w, "  </ModelVariables>");
    let _ = writeln!(w, "  <ModelStructure>");
    for v in vars.iter().filter(|v| v.causality == Causality::Output) {
        let _ = writeln!(w, r#"    <Output valueReference="{}"/>"#, v.vr);
    }
    for v in vars.iter().filter(|v| v.causality == Causality::Output) {
        let _ = writeln!(w, r#"    <InitialUnknown valueReference="{}"/>"#, v.vr);
    }
    let _ = writeln!(w, "  </ModelStructure>");
    let _ = writeln!(w, "</fmiModelDescription>");
    Ok(x)
}
