//! The `[bake]` section of a pipeline file: material and spring parameters, with units, and
//! the paper's values as defaults (Luo, Pronost & Egges 2013, §4; DESIGN §2).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nape_rig::units::{Kind, parse};
use serde::Deserialize;

use crate::error::BakeError;

/// A quantity as written in the pipeline file (`"50 MPa"`).
type Quantity = String;

/// The `[bake]` section as written.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BakeSection {
    /// Directory of the rig tables (`masses.toml`, `joints.toml`, `actuators.toml`,
    /// `ligaments.toml`), relative to the pipeline file; nape's embedded `data/` otherwise.
    pub tables: Option<PathBuf>,
    /// Material of every FE muscle.
    #[serde(default)]
    pub muscle: MaterialSection,
    /// Per-muscle material overrides, by body name (`[bake.muscles.trapezius-left]`).
    #[serde(default)]
    pub muscles: BTreeMap<String, MaterialSection>,
    /// Epidermal springs (skin mesh edges).
    #[serde(default)]
    pub epidermal: SpringSection,
    /// Connecting springs (skin vertex to the body under it).
    #[serde(default)]
    pub connecting: SpringSection,
    /// Soft-constraint springs (FE node to bone); the stiffness defaults to the constraint
    /// file's.
    #[serde(default)]
    pub constraint: SpringSection,
    /// Tie springs across the gaps between the pieces of one FE body (`crate::ties`).
    #[serde(default)]
    pub tie: TieSection,
    /// Mass of the skin per area, lumped to its vertices (default `2.2 kg/m2`: skin of density
    /// 1.1 g/cm³ and 2 mm thickness).
    pub skin_areal_density: Option<Quantity>,
    /// How far the stored render/collision surface of a rigid body may depart from its
    /// cleaned surface (`"0.1 mm"` by default; `"0 mm"` keeps every triangle): each surface is
    /// simplified to that error (meshoptimizer, vertices kept in place). Mass properties and
    /// frames always come from the full surface.
    pub surface_error: Option<Quantity>,
}

/// A material as written; missing fields take the defaults.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSection {
    /// Young's modulus (`"50 MPa"`).
    pub youngs_modulus: Option<Quantity>,
    /// Poisson's ratio (dimensionless).
    pub poisson_ratio: Option<f64>,
    /// Density (`"1060 kg/m3"`).
    pub density: Option<Quantity>,
    /// Rayleigh mass-proportional damping (`"2 1/s"`).
    pub rayleigh_alpha: Option<Quantity>,
    /// Rayleigh stiffness-proportional damping (`"0.001 s"`).
    pub rayleigh_beta: Option<Quantity>,
}

/// A spring family as written.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringSection {
    /// Stiffness (`"1200 N/m"`).
    pub stiffness: Option<Quantity>,
    /// Damping on the length rate (`"0.05 N s/m"`); stored per spring as a strain-rate
    /// damping `d = c · l₀`.
    pub damping: Option<Quantity>,
}

/// The `[bake.tie]` section as written; missing fields take [`crate::ties::DEFAULT_TIES`].
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TieSection {
    /// Widest gap between two pieces of one FE body that is tied (`"6 mm"`; the default
    /// `"0 mm"`: no ties).
    pub gap: Option<Quantity>,
    /// Nodes within the smallest gap plus this are tied (`"1.5 mm"`).
    pub band: Option<Quantity>,
    /// Nodes of the other piece each tied node is joined to (3).
    pub neighbours: Option<usize>,
    /// Stiffness of each tie (`"3e4 N/m"`).
    pub stiffness: Option<Quantity>,
    /// Damping on the length rate of each tie (`"30 N s/m"`); by default the muscle's
    /// Rayleigh β times the tie's stiffness.
    pub damping: Option<Quantity>,
}

/// A spring family in SI units.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SpringParams {
    /// Stiffness, N/m (`None`: from the artifact that defines the springs).
    pub stiffness: Option<f64>,
    /// Damping on the length rate, N·s/m.
    pub damping: f64,
}

/// Every bake parameter in SI units.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BakeParams {
    /// Rig tables directory, resolved (`None`: the embedded tables).
    pub tables: Option<PathBuf>,
    /// Default muscle material.
    #[serde(serialize_with = "serialize_material")]
    pub muscle: nape_format::Material,
    /// Per-muscle materials.
    #[serde(serialize_with = "serialize_materials")]
    pub muscles: BTreeMap<String, nape_format::Material>,
    /// Epidermal springs.
    pub epidermal: SpringParams,
    /// Connecting springs.
    pub connecting: SpringParams,
    /// Soft-constraint springs.
    pub constraint: SpringParams,
    /// Tie springs inside FE bodies.
    pub tie: crate::ties::TieParams,
    /// Skin mass per area, kg/m².
    pub skin_areal_density: f64,
    /// Largest departure of a stored rigid surface from the cleaned one, m (0: not simplified).
    pub surface_error: f64,
}

/// A material in the bake report (`params.muscle`, `params.muscles`), named fields in SI
/// units: what the bake writes and what readers of the report (nape-study's peers) read back.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, Deserialize)]
pub struct MaterialRecord {
    /// Young's modulus E, Pa.
    pub youngs_modulus_pa: f64,
    /// Poisson's ratio ν.
    pub poisson_ratio: f64,
    /// Density, kg/m³.
    pub density_kg_per_m3: f64,
    /// Rayleigh mass-proportional damping α, 1/s.
    pub rayleigh_alpha_per_s: f64,
    /// Rayleigh stiffness-proportional damping β, s.
    pub rayleigh_beta_s: f64,
}

impl From<&nape_format::Material> for MaterialRecord {
    fn from(m: &nape_format::Material) -> Self {
        MaterialRecord {
            youngs_modulus_pa: m.youngs_modulus,
            poisson_ratio: m.poisson_ratio,
            density_kg_per_m3: m.density,
            rayleigh_alpha_per_s: m.rayleigh_alpha,
            rayleigh_beta_s: m.rayleigh_beta,
        }
    }
}

impl From<MaterialRecord> for nape_format::Material {
    fn from(m: MaterialRecord) -> Self {
        nape_format::Material {
            youngs_modulus: m.youngs_modulus_pa,
            poisson_ratio: m.poisson_ratio,
            density: m.density_kg_per_m3,
            rayleigh_alpha: m.rayleigh_alpha_per_s,
            rayleigh_beta: m.rayleigh_beta_s,
        }
    }
}

fn serialize_material<S: serde::Serializer>(
    m: &nape_format::Material,
    s: S,
) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&MaterialRecord::from(m), s)
}

fn serialize_materials<S: serde::Serializer>(
    m: &BTreeMap<String, nape_format::Material>,
    s: S,
) -> Result<S::Ok, S::Error> {
    let records: BTreeMap<&String, MaterialRecord> = m.iter().map(|(k, v)| (k, v.into())).collect();
    serde::Serialize::serialize(&records, s)
}

/// The paper's muscle: E = 50 MPa, ν = 0.4 (§4); density of skeletal muscle 1060 kg/m³;
/// Rayleigh α = 2 /s, β = 1 ms (ours: the paper gives none; β damps the element modes above
/// ~1 kHz strongly and leaves the motion's below 20 Hz nearly undamped).
pub const DEFAULT_MUSCLE: nape_format::Material = nape_format::Material {
    youngs_modulus: 50e6,
    poisson_ratio: 0.4,
    density: 1060.0,
    rayleigh_alpha: 2.0,
    rayleigh_beta: 1e-3,
};

impl BakeParams {
    /// The parameters with every default (no `[bake]` section).
    pub fn defaults() -> BakeParams {
        BakeParams {
            tables: None,
            muscle: DEFAULT_MUSCLE,
            muscles: BTreeMap::new(),
            epidermal: SpringParams {
                stiffness: Some(1.2e3),
                damping: 0.05,
            },
            connecting: SpringParams {
                stiffness: Some(0.5e3),
                damping: 0.05,
            },
            constraint: SpringParams {
                stiffness: None,
                damping: 0.1,
            },
            tie: crate::ties::DEFAULT_TIES,
            skin_areal_density: 2.2,
            surface_error: 1e-4,
        }
    }

    /// Converts a section to SI, naming `file` and the field on a bad value. Relative paths
    /// start at `base` (the pipeline file's directory).
    pub fn from_section(
        section: &BakeSection,
        file: &Path,
        base: &Path,
    ) -> Result<BakeParams, BakeError> {
        let bad = |field: &str, message: String| BakeError::Parameter {
            file: file.to_path_buf(),
            field: field.to_string(),
            message,
        };
        let quantity = |field: &str, value: &Option<Quantity>, kind: Kind, default: f64| match value
        {
            None => Ok(default),
            Some(s) => parse(s, kind).map_err(|e| bad(field, e)),
        };
        let d = BakeParams::defaults();
        let material = |field: &str,
                        m: &MaterialSection,
                        base: nape_format::Material|
         -> Result<nape_format::Material, BakeError> {
            let out = nape_format::Material {
                youngs_modulus: quantity(
                    &format!("{field}.youngs_modulus"),
                    &m.youngs_modulus,
                    Kind::Pressure,
                    base.youngs_modulus,
                )?,
                poisson_ratio: m.poisson_ratio.unwrap_or(base.poisson_ratio),
                density: quantity(
                    &format!("{field}.density"),
                    &m.density,
                    Kind::Density,
                    base.density,
                )?,
                rayleigh_alpha: quantity(
                    &format!("{field}.rayleigh_alpha"),
                    &m.rayleigh_alpha,
                    Kind::Rate,
                    base.rayleigh_alpha,
                )?,
                rayleigh_beta: quantity(
                    &format!("{field}.rayleigh_beta"),
                    &m.rayleigh_beta,
                    Kind::Time,
                    base.rayleigh_beta,
                )?,
            };
            if out.youngs_modulus <= 0.0 {
                return Err(bad(field, "Young's modulus must be positive".into()));
            }
            if out.poisson_ratio.is_nan() || out.poisson_ratio <= -1.0 || out.poisson_ratio >= 0.5 {
                return Err(bad(field, "Poisson's ratio must lie in (-1, 0.5)".into()));
            }
            if out.density <= 0.0 {
                return Err(bad(field, "density must be positive".into()));
            }
            if out.rayleigh_alpha < 0.0 || out.rayleigh_beta < 0.0 {
                return Err(bad(field, "Rayleigh coefficients must be ≥ 0".into()));
            }
            Ok(out)
        };
        let spring = |field: &str,
                      s: &SpringSection,
                      base: SpringParams|
         -> Result<SpringParams, BakeError> {
            let stiffness = match &s.stiffness {
                None => base.stiffness,
                Some(v) => Some(
                    parse(v, Kind::Stiffness).map_err(|e| bad(&format!("{field}.stiffness"), e))?,
                ),
            };
            let damping = quantity(
                &format!("{field}.damping"),
                &s.damping,
                Kind::LinearDamping,
                base.damping,
            )?;
            if stiffness.is_some_and(|k| k <= 0.0) {
                return Err(bad(field, "stiffness must be positive".into()));
            }
            if damping < 0.0 {
                return Err(bad(field, "damping must be ≥ 0".into()));
            }
            Ok(SpringParams { stiffness, damping })
        };
        let muscle = material("bake.muscle", &section.muscle, d.muscle)?;
        let mut muscles = BTreeMap::new();
        for (name, m) in &section.muscles {
            muscles.insert(
                name.clone(),
                material(&format!("bake.muscles.{name}"), m, muscle)?,
            );
        }
        let skin_areal_density = quantity(
            "bake.skin_areal_density",
            &section.skin_areal_density,
            Kind::ArealDensity,
            d.skin_areal_density,
        )?;
        if skin_areal_density <= 0.0 {
            return Err(bad(
                "bake.skin_areal_density",
                "must be positive".to_string(),
            ));
        }
        let t = &section.tie;
        let length = |field: &str, v: &Option<Quantity>, default: f64| match v {
            None => Ok(default),
            Some(v) => nape_mesh::quantity::parse_length_or_zero(v).map_err(|e| bad(field, e)),
        };
        let tie = crate::ties::TieParams {
            gap: length("bake.tie.gap", &t.gap, d.tie.gap)?,
            band: length("bake.tie.band", &t.band, d.tie.band)?,
            neighbours: t.neighbours.unwrap_or(d.tie.neighbours),
            stiffness: quantity(
                "bake.tie.stiffness",
                &t.stiffness,
                Kind::Stiffness,
                d.tie.stiffness,
            )?,
            damping: match &t.damping {
                None => d.tie.damping,
                Some(v) => {
                    Some(parse(v, Kind::LinearDamping).map_err(|e| bad("bake.tie.damping", e))?)
                }
            },
        };
        if tie.gap < 0.0 || tie.band < 0.0 {
            return Err(bad("bake.tie", "gap and band must be ≥ 0".into()));
        }
        if tie.stiffness <= 0.0 || tie.damping.is_some_and(|c| c < 0.0) {
            return Err(bad(
                "bake.tie",
                "stiffness must be positive and damping ≥ 0".into(),
            ));
        }
        if tie.gap > 0.0 && tie.neighbours == 0 {
            return Err(bad(
                "bake.tie.neighbours",
                "must be at least 1 (or set gap = \"0 mm\")".into(),
            ));
        }
        let surface_error = match &section.surface_error {
            None => d.surface_error,
            Some(v) => nape_mesh::quantity::parse_length_or_zero(v)
                .map_err(|e| bad("bake.surface_error", e))?,
        };
        Ok(BakeParams {
            surface_error,
            tables: section.tables.as_ref().map(|t| base.join(t)),
            muscle,
            muscles,
            epidermal: spring("bake.epidermal", &section.epidermal, d.epidermal)?,
            connecting: spring("bake.connecting", &section.connecting, d.connecting)?,
            constraint: spring("bake.constraint", &section.constraint, d.constraint)?,
            tie,
            skin_areal_density,
        })
    }

    /// The material of the FE body `name`.
    pub fn material_of(&self, name: &str) -> nape_format::Material {
        self.muscles.get(name).copied().unwrap_or(self.muscle)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section(text: &str) -> BakeSection {
        toml::from_str(text).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn a_reported_material_reads_back_as_the_material() {
        let mut params = BakeParams::defaults();
        let mut soft = DEFAULT_MUSCLE;
        soft.youngs_modulus = 20e3;
        soft.rayleigh_alpha = 0.5;
        params.muscles.insert("sternohyoid".into(), soft);
        let json = serde_json::to_value(&params).unwrap();
        let read = |v: &serde_json::Value| -> nape_format::Material {
            serde_json::from_value::<MaterialRecord>(v.clone())
                .unwrap()
                .into()
        };
        assert_eq!(read(&json["muscle"]), DEFAULT_MUSCLE);
        assert_eq!(read(&json["muscles"]["sternohyoid"]), soft);
    }

    #[test]
    fn defaults_are_the_papers_and_units_convert() {
        let p = BakeParams::from_section(&section(""), Path::new("p.toml"), Path::new("."))
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p, BakeParams::defaults());
        assert_eq!(p.muscle.youngs_modulus, 50e6);
        assert_eq!(p.epidermal.stiffness, Some(1200.0));
        assert_eq!(p.connecting.stiffness, Some(500.0));
        let p = BakeParams::from_section(
            &section(
                "tables = \"t\"\n[muscle]\nyoungs_modulus = \"20 kPa\"\n\
                 [muscles.trapezius-left]\npoisson_ratio = 0.45\n\
                 [epidermal]\nstiffness = \"2 N/mm\"\n",
            ),
            Path::new("p.toml"),
            Path::new("/base"),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p.tables.as_deref(), Some(Path::new("/base/t")));
        assert_eq!(p.muscle.youngs_modulus, 20e3);
        let trap = p.material_of("trapezius-left");
        assert_eq!((trap.youngs_modulus, trap.poisson_ratio), (20e3, 0.45));
        assert_eq!(p.material_of("other").poisson_ratio, 0.4);
        assert_eq!(p.epidermal.stiffness, Some(2000.0));
        assert_eq!(p.surface_error, 1e-4);
        let p = BakeParams::from_section(
            &section("surface_error = \"0 mm\"\n"),
            Path::new("p.toml"),
            Path::new("."),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p.surface_error, 0.0);
    }

    #[test]
    fn bad_values_name_the_file_and_field() {
        for (text, field) in [
            (
                "[muscle]\nyoungs_modulus = \"50\"\n",
                "bake.muscle.youngs_modulus",
            ),
            ("[muscle]\npoisson_ratio = 0.5\n", "bake.muscle"),
            ("[epidermal]\nstiffness = \"-3 N/m\"\n", "bake.epidermal"),
            ("skin_areal_density = \"2 kg\"\n", "bake.skin_areal_density"),
        ] {
            let e = BakeParams::from_section(&section(text), Path::new("p.toml"), Path::new("."))
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            assert!(e.contains("p.toml") && e.contains(field), "{text}: {e}");
        }
    }
}
