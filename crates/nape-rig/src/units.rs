//! Quantities with units in the rig tables (`"0.2 kg"`, `"40 N"`, `"6000 N/m"`, `"10 deg"`),
//! converted to SI. Lengths use [`nape_mesh::quantity::parse_length`].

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
    let (value, unit) = nape_mesh::quantity::number_and_unit(s)?;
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
