//! Length units that inputs declare; everything inside nape is in metres.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// A length unit an input file is authored in.
///
/// Every mesh that enters nape declares one; readers scale positions by
/// [`LengthUnit::metres`] so that the rest of the code only sees SI units.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum LengthUnit {
    /// Millimetre (BodyParts3D).
    #[serde(rename = "mm")]
    Millimetre,
    /// Centimetre.
    #[serde(rename = "cm")]
    Centimetre,
    /// Decimetre (MakeHuman).
    #[serde(rename = "dm")]
    Decimetre,
    /// Metre (glTF, nape's internal unit).
    #[serde(rename = "m")]
    Metre,
    /// International inch (25.4 mm).
    #[serde(rename = "in")]
    Inch,
}

impl LengthUnit {
    /// All units, in the order they are listed to users.
    pub const ALL: [LengthUnit; 5] = [
        LengthUnit::Millimetre,
        LengthUnit::Centimetre,
        LengthUnit::Decimetre,
        LengthUnit::Metre,
        LengthUnit::Inch,
    ];

    /// How many metres one of this unit is.
    pub fn metres(self) -> f64 {
        match self {
            LengthUnit::Millimetre => 1e-3,
            LengthUnit::Centimetre => 1e-2,
            LengthUnit::Decimetre => 1e-1,
            LengthUnit::Metre => 1.0,
            LengthUnit::Inch => 0.0254,
        }
    }

    /// The short symbol used on the command line and in manifests (`mm`, `cm`, ...).
    pub fn symbol(self) -> &'static str {
        match self {
            LengthUnit::Millimetre => "mm",
            LengthUnit::Centimetre => "cm",
            LengthUnit::Decimetre => "dm",
            LengthUnit::Metre => "m",
            LengthUnit::Inch => "in",
        }
    }
}

impl fmt::Display for LengthUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.symbol())
    }
}

/// The error for a unit name that is not one of `mm`, `cm`, `dm`, `m`, `in`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown length unit {0:?} (expected one of mm, cm, dm, m, in)")]
pub struct UnknownUnit(pub String);

impl FromStr for LengthUnit {
    type Err = UnknownUnit;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mm" | "millimetre" | "millimeter" | "millimetres" | "millimeters" => {
                Ok(LengthUnit::Millimetre)
            }
            "cm" | "centimetre" | "centimeter" | "centimetres" | "centimeters" => {
                Ok(LengthUnit::Centimetre)
            }
            "dm" | "decimetre" | "decimeter" | "decimetres" | "decimeters" => {
                Ok(LengthUnit::Decimetre)
            }
            "m" | "metre" | "meter" | "metres" | "meters" => Ok(LengthUnit::Metre),
            "in" | "inch" | "inches" => Ok(LengthUnit::Inch),
            _ => Err(UnknownUnit(s.to_string())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symbols_round_trip_through_from_str() {
        for unit in LengthUnit::ALL {
            assert_eq!(unit.symbol().parse::<LengthUnit>(), Ok(unit));
        }
    }

    #[test]
    fn unknown_unit_is_rejected_with_the_list() {
        let err = "furlong".parse::<LengthUnit>().unwrap_err();
        assert!(err.to_string().contains("mm, cm, dm, m, in"));
    }

    #[test]
    fn factors_are_exact_ratios() {
        assert_eq!(LengthUnit::Millimetre.metres() * 1000.0, 1.0);
        assert_eq!(
            LengthUnit::Inch.metres() / LengthUnit::Millimetre.metres(),
            25.4
        );
    }
}
