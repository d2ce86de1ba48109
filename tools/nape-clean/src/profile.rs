//! `nape-clean` profile files: the fields of [`CleanProfile`] at the top level, and optional
//! `[role.<name>]` tables that override some of them for one role when a whole anatomy is
//! cleaned.
//!
//! ```toml
//! weld_tolerance_m = 1e-6
//! keep_components = "largest"
//!
//! [role.skull]
//! decimate = { max_faces = 20000 }
//!
//! [role.trapezius]
//! clip = { box = { min_m = [-0.2, -0.2, 1.35], max_m = [0.2, 0.2, 1.6] } }
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nape_manifest::Role;
use nape_mesh::LengthUnit;
use nape_mesh::clean::CleanProfile;

/// A profile file: base settings and per-role overrides (already merged and validated).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ProfileFile {
    /// Settings for every input.
    pub base: CleanProfile,
    /// Role-specific settings: the base with that role's table laid over it.
    pub roles: BTreeMap<Role, CleanProfile>,
}

/// Why a profile file is unusable.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The profile file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The TOML is malformed, has unknown fields, or a setting is invalid.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The profile file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl ProfileFile {
    /// Reads and validates a profile file.
    pub fn load(path: &Path) -> Result<ProfileFile, ProfileError> {
        let text = std::fs::read_to_string(path).map_err(|source| ProfileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses and validates profile text; `path` is used in messages.
    pub fn parse(text: &str, path: &Path) -> Result<ProfileFile, ProfileError> {
        let invalid = |message: String| ProfileError::Invalid {
            path: path.to_path_buf(),
            message: message.trim_end().trim_end_matches('.').to_string(),
        };
        let mut table: toml::Table = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
        let role_tables = match table.remove("role") {
            None => toml::Table::new(),
            Some(toml::Value::Table(t)) => t,
            Some(_) => {
                return Err(invalid(
                    "`role` must be a table of [role.<name>] tables".into(),
                ));
            }
        };
        let base: CleanProfile = toml::Value::Table(table.clone())
            .try_into()
            .map_err(|e: toml::de::Error| invalid(e.to_string()))?;
        base.validate().map_err(|e| invalid(e.to_string()))?;
        let mut roles = BTreeMap::new();
        for (name, value) in role_tables {
            let role: Role = toml::Value::String(name.clone()).try_into().map_err(|_| {
                invalid(format!(
                    "[role.{name}]: unknown role (see the manifest roles)"
                ))
            })?;
            let toml::Value::Table(over) = value else {
                return Err(invalid(format!("[role.{name}] must be a table")));
            };
            let mut merged = table.clone();
            merged.extend(over);
            let p: CleanProfile = toml::Value::Table(merged)
                .try_into()
                .map_err(|e: toml::de::Error| invalid(format!("[role.{name}]: {e}")))?;
            p.validate()
                .map_err(|e| invalid(format!("[role.{name}]: {e}")))?;
            roles.insert(role, p);
        }
        Ok(ProfileFile { base, roles })
    }

    /// The settings for one role.
    pub fn for_role(&self, role: Role) -> &CleanProfile {
        self.roles.get(&role).unwrap_or(&self.base)
    }
}

/// Why a length could not be parsed.
#[derive(Debug, thiserror::Error)]
#[error("{0:?} is not a length with units (e.g. 2.5mm, 0.1cm, 1e-6m)")]
pub struct LengthError(pub String);

/// Parses a length with units (`2.5mm`, `0.001 m`, `1in`) into metres. A bare `0` is
/// accepted; any other number needs units.
pub fn parse_length(text: &str) -> Result<f64, LengthError> {
    let t = text.trim();
    let split = t
        .find(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E')
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let value: f64 = num
        .trim()
        .parse()
        .map_err(|_| LengthError(text.to_string()))?;
    if !value.is_finite() || value < 0.0 {
        return Err(LengthError(text.to_string()));
    }
    if unit.trim().is_empty() {
        return if value == 0.0 {
            Ok(0.0)
        } else {
            Err(LengthError(text.to_string()))
        };
    }
    let unit: LengthUnit = unit
        .trim()
        .parse()
        .map_err(|_| LengthError(text.to_string()))?;
    Ok(value * unit.metres())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nape_mesh::clean::{DecimateTarget, KeepComponents};

    #[test]
    fn lengths_take_units() {
        assert_eq!(parse_length("2.5mm").unwrap(), 2.5e-3);
        assert_eq!(parse_length("1e-6 m").unwrap(), 1e-6);
        assert_eq!(parse_length("2in").unwrap(), 0.0508);
        assert_eq!(parse_length("0").unwrap(), 0.0);
        assert!(parse_length("2.5").is_err());
        assert!(parse_length("-1mm").is_err());
        assert!(parse_length("1 furlong").is_err());
    }

    #[test]
    fn role_tables_override_the_base() {
        let text = r#"
            keep_components = "all"
            [role.skull]
            decimate = { max_faces = 2000 }
        "#;
        let p = ProfileFile::parse(text, Path::new("p.toml")).unwrap();
        assert_eq!(p.base.keep_components, KeepComponents::All);
        let skull = p.for_role(Role::Skull);
        assert_eq!(skull.keep_components, KeepComponents::All);
        assert_eq!(
            skull.decimate,
            Some(DecimateTarget {
                max_faces: Some(2000),
                max_error_m: None,
                avoid_crossings: false
            })
        );
        assert_eq!(p.for_role(Role::C3).decimate, None);
    }

    #[test]
    fn unknown_fields_and_roles_are_errors_naming_the_file() {
        let e = ProfileFile::parse("weld = 3", Path::new("prof.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("prof.toml:") && e.contains("weld"), "{e}");
        let e = ProfileFile::parse("[role.elbow]\norient = false", Path::new("prof.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("elbow"), "{e}");
    }
}
