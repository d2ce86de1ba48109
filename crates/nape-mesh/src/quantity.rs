//! Quantities with units: lengths (`2.5mm`, `0.25 cm`, `0.0025m`) and volumes (`1000mm3`,
//! `1 cm3`, `1e-6m3`, also written `mm^3` or `mm³`) on the command line, and every other
//! quantity of the authored tables, pipelines and scenes ([`parse`] with a [`Kind`]: `"0.2 kg"`,
//! `"40 N"`, `"6000 N/m"`, `"10 deg"`, `"50 MPa"`, `"250 ms"`). Values come back in SI.

use crate::LengthUnit;

/// Splits `"<number><unit>"` (spaces allowed between) into the finite number and the trimmed
/// unit text, for parsers of other quantities.
pub fn number_and_unit(s: &str) -> Result<(f64, &str), String> {
    let s = s.trim();
    let end = s
        .char_indices()
        .find(|&(i, c)| {
            !(c.is_ascii_digit()
                || c == '.'
                || c == '+'
                || c == '-'
                || ((c == 'e' || c == 'E')
                    && s[i + 1..]
                        .starts_with(|n: char| n.is_ascii_digit() || n == '-' || n == '+')))
        })
        .map_or(s.len(), |(i, _)| i);
    let (num, unit) = s.split_at(end);
    let value: f64 = num
        .parse()
        .map_err(|_| format!("{s:?} does not start with a number"))?;
    if !value.is_finite() {
        return Err(format!("{s:?} is not a finite number"));
    }
    Ok((value, unit.trim()))
}

/// Parses a positive length with a unit into metres.
pub fn parse_length(s: &str) -> Result<f64, String> {
    let m = parse_length_or_zero(s)?;
    if m <= 0.0 {
        return Err(format!("{s:?} must be positive"));
    }
    Ok(m)
}

/// Parses a length with a unit into metres, zero allowed, negative not.
pub fn parse_length_or_zero(s: &str) -> Result<f64, String> {
    let (v, unit) = number_and_unit(s)?;
    if unit.is_empty() {
        return Err(format!("{s:?} has no unit; write e.g. 2.5mm or 0.0025m"));
    }
    let u: LengthUnit = unit.parse().map_err(|e| format!("{e}"))?;
    if v < 0.0 {
        return Err(format!("{s:?} must not be negative"));
    }
    Ok(v * u.metres())
}

/// Parses a positive volume with a cubic unit into m³.
pub fn parse_volume(s: &str) -> Result<f64, String> {
    let (v, unit) = number_and_unit(s)?;
    if unit.is_empty() {
        return Err(format!("{s:?} has no unit; write e.g. 1000mm3 or 1e-6m3"));
    }
    let base = unit
        .strip_suffix("^3")
        .or_else(|| unit.strip_suffix('3'))
        .or_else(|| unit.strip_suffix('³'))
        .ok_or_else(|| format!("{s:?}: a volume unit ends in 3, e.g. mm3, cm3, m3"))?;
    let u: LengthUnit = base.parse().map_err(|e| format!("{e}"))?;
    if v <= 0.0 {
        return Err(format!("{s:?} must be positive"));
    }
    Ok(v * u.metres().powi(3))
}

/// What a quantity measures, with the units it may be written in and their SI factors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Mass: kg, g.
    Mass,
    /// Density: kg/m3, g/cm3.
    Density,
    /// Force: N.
    Force,
    /// Stiffness: N/m, N/mm.
    Stiffness,
    /// Damping on a length rate: N s/m.
    LinearDamping,
    /// Damping on a strain rate: N s.
    StrainDamping,
    /// Angle: deg, rad.
    Angle,
    /// Time: s, ms.
    Time,
    /// Pressure or elastic modulus: Pa, kPa, MPa, GPa.
    Pressure,
    /// Mass per area: kg/m2, g/cm2.
    ArealDensity,
    /// Acceleration: m/s2.
    Acceleration,
    /// Rate (inverse time): 1/s, Hz.
    Rate,
}

impl Kind {
    fn units(self) -> &'static [(&'static str, f64)] {
        match self {
            Kind::Mass => &[("kg", 1.0), ("g", 1e-3)],
            Kind::Density => &[
                ("kg/m3", 1.0),
                ("kg/m^3", 1.0),
                ("g/cm3", 1e3),
                ("g/cm^3", 1e3),
            ],
            Kind::Force => &[("N", 1.0)],
            Kind::Stiffness => &[("N/m", 1.0), ("N/mm", 1e3)],
            Kind::LinearDamping => &[("N s/m", 1.0), ("N*s/m", 1.0), ("Ns/m", 1.0)],
            Kind::StrainDamping => &[("N s", 1.0), ("N*s", 1.0), ("Ns", 1.0)],
            Kind::Angle => &[("deg", std::f64::consts::PI / 180.0), ("rad", 1.0)],
            Kind::Time => &[("s", 1.0), ("ms", 1e-3)],
            Kind::Pressure => &[("Pa", 1.0), ("kPa", 1e3), ("MPa", 1e6), ("GPa", 1e9)],
            Kind::ArealDensity => &[
                ("kg/m2", 1.0),
                ("kg/m^2", 1.0),
                ("g/cm2", 10.0),
                ("g/cm^2", 10.0),
            ],
            Kind::Acceleration => &[("m/s2", 1.0), ("m/s^2", 1.0)],
            Kind::Rate => &[("1/s", 1.0), ("Hz", 1.0)],
        }
    }

    fn name(self) -> &'static str {
        match self {
            Kind::Mass => "a mass",
            Kind::Density => "a density",
            Kind::Force => "a force",
            Kind::Stiffness => "a stiffness",
            Kind::LinearDamping => "a damping",
            Kind::StrainDamping => "a strain-rate damping",
            Kind::Angle => "an angle",
            Kind::Time => "a time",
            Kind::Pressure => "a pressure or modulus",
            Kind::ArealDensity => "a mass per area",
            Kind::Acceleration => "an acceleration",
            Kind::Rate => "a rate",
        }
    }
}

/// Parses `"<number> <unit>"` into SI. Negative values are allowed (angles); callers check
/// signs.
pub fn parse(s: &str, kind: Kind) -> Result<f64, String> {
    let (value, unit) = number_and_unit(s)?;
    let units = kind.units();
    let expected = units.iter().map(|u| u.0).collect::<Vec<_>>().join(", ");
    if unit.is_empty() {
        return Err(format!(
            "{s:?} has no unit; {} is written with one of {expected}",
            kind.name()
        ));
    }
    units
        .iter()
        .find(|(u, _)| *u == unit)
        .map(|(_, f)| value * f)
        .ok_or_else(|| {
            format!(
                "{s:?}: unit {unit:?} is not {} unit (expected one of {expected})",
                kind.name()
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths() {
        assert!((parse_length("2.5mm").unwrap() - 2.5e-3).abs() < 1e-15);
        assert!((parse_length(" 0.25 cm ").unwrap() - 2.5e-3).abs() < 1e-15);
        assert!((parse_length("2.5e-3m").unwrap() - 2.5e-3).abs() < 1e-15);
        assert!(parse_length("2.5").unwrap_err().contains("no unit"));
        assert!(parse_length("2.5 furlong").is_err());
        assert!(parse_length("-1mm").is_err());
        assert!(parse_length("mm").is_err());
        assert!(parse_length("0mm").is_err());
        assert_eq!(parse_length_or_zero("0mm"), Ok(0.0));
        assert!(parse_length_or_zero("-0.1mm").is_err());
    }

    #[test]
    fn volumes() {
        assert!((parse_volume("1000mm3").unwrap() - 1e-6).abs() < 1e-18);
        assert!((parse_volume("1 cm^3").unwrap() - 1e-6).abs() < 1e-18);
        assert!((parse_volume("1e-6m³").unwrap() - 1e-6).abs() < 1e-18);
        assert!(parse_volume("1000mm").unwrap_err().contains("ends in 3"));
        assert!(parse_volume("1000").is_err());
        assert!(parse_volume("0mm3").is_err());
    }

    #[test]
    fn units_convert_and_bad_ones_are_named() {
        assert_eq!(parse("0.2 kg", Kind::Mass), Ok(0.2));
        assert!((parse("47 g", Kind::Mass).unwrap() - 0.047).abs() < 1e-15);
        assert_eq!(parse("1.3 g/cm3", Kind::Density), Ok(1300.0));
        assert_eq!(parse("6 N/mm", Kind::Stiffness), Ok(6000.0));
        assert!((parse("-10 deg", Kind::Angle).unwrap() + 10f64.to_radians()).abs() < 1e-15);
        assert!(parse("0.2", Kind::Mass).unwrap_err().contains("no unit"));
        let e = parse("0.2 lb", Kind::Mass).unwrap_err();
        assert!(e.contains("\"lb\"") && e.contains("kg"), "{e}");
        assert!(parse("kg", Kind::Mass).is_err());
        assert_eq!(parse("0.1 N s/m", Kind::LinearDamping), Ok(0.1));
        assert_eq!(parse("0 N s", Kind::StrainDamping), Ok(0.0));
        assert_eq!(parse("50 MPa", Kind::Pressure), Ok(50e6));
        assert_eq!(parse("250 ms", Kind::Time), Ok(0.25));
        assert_eq!(parse("0.22 g/cm2", Kind::ArealDensity), Ok(2.2));
        assert_eq!(parse("9.81 m/s2", Kind::Acceleration), Ok(9.81));
        assert_eq!(parse("0.5 1/s", Kind::Rate), Ok(0.5));
    }
}
