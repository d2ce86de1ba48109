//! Role manifests: a small authored TOML file that says which mesh file is which part of the
//! anatomy, on which side, and in which units.
//!
//! Every stage after cleaning reads anatomy through a manifest, so the procedural phantom and
//! real data sets are handled alike. Several files may share a role and side; together they
//! form one body (the BodyParts3D skull is 21 bones).
//!
//! ```toml
//! [anatomy]
//! name = "phantom"
//!
//! [[mesh]]
//! file = "skull.obj"
//! role = "skull"
//! side = "none"
//! units = "m"
//! ```

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use nape_mesh::LengthUnit;
use serde::{Deserialize, Serialize};

/// The anatomical role of a mesh: which body of the neck model it belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Role {
    /// Cranium (merged into one rigid body).
    #[serde(rename = "skull")]
    Skull,
    /// The jaw, its own rigid body for jaw opening.
    #[serde(rename = "mandible")]
    Mandible,
    /// Atlas.
    #[serde(rename = "C1")]
    C1,
    /// Axis.
    #[serde(rename = "C2")]
    C2,
    /// Third cervical vertebra.
    #[serde(rename = "C3")]
    C3,
    /// Fourth cervical vertebra.
    #[serde(rename = "C4")]
    C4,
    /// Fifth cervical vertebra.
    #[serde(rename = "C5")]
    C5,
    /// Sixth cervical vertebra.
    #[serde(rename = "C6")]
    C6,
    /// Seventh cervical vertebra.
    #[serde(rename = "C7")]
    C7,
    /// Hyoid bone.
    #[serde(rename = "hyoid")]
    Hyoid,
    /// Thyroid cartilage.
    #[serde(rename = "thyroid")]
    Thyroid,
    /// Cricoid cartilage.
    #[serde(rename = "cricoid")]
    Cricoid,
    /// Sternum, clavicles, scapulae, costal cartilage and T1–T3, merged into one rigid body.
    #[serde(rename = "base")]
    Base,
    /// Sternocleidomastoid muscle (FE, hexahedral extrusion).
    #[serde(rename = "sternocleidomastoid")]
    Sternocleidomastoid,
    /// Sternohyoid muscle (FE, hexahedral extrusion).
    #[serde(rename = "sternohyoid")]
    Sternohyoid,
    /// Thyrohyoid muscle (FE, hexahedral extrusion).
    #[serde(rename = "thyrohyoid")]
    Thyrohyoid,
    /// Trapezius (its neck part is tetrahedralized).
    #[serde(rename = "trapezius")]
    Trapezius,
    /// The skin surface.
    #[serde(rename = "skin")]
    Skin,
    /// An intervertebral disc (not used by the paper's model).
    #[serde(rename = "intervertebral-disc")]
    IntervertebralDisc,
}

/// What kind of body a role becomes in the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoleKind {
    /// A rigid bone or cartilage.
    Rigid,
    /// A deformable finite-element muscle.
    Muscle,
    /// The skin surface.
    Skin,
    /// Present in the data but not part of the model.
    Unused,
}

impl Role {
    /// Every role, in the order bodies are listed.
    pub const ALL: [Role; 19] = [
        Role::Skull,
        Role::Mandible,
        Role::C1,
        Role::C2,
        Role::C3,
        Role::C4,
        Role::C5,
        Role::C6,
        Role::C7,
        Role::Hyoid,
        Role::Thyroid,
        Role::Cricoid,
        Role::Base,
        Role::Sternocleidomastoid,
        Role::Sternohyoid,
        Role::Thyrohyoid,
        Role::Trapezius,
        Role::Skin,
        Role::IntervertebralDisc,
    ];

    /// The name used in manifests (`skull`, `C3`, `sternohyoid`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Role::Skull => "skull",
            Role::Mandible => "mandible",
            Role::C1 => "C1",
            Role::C2 => "C2",
            Role::C3 => "C3",
            Role::C4 => "C4",
            Role::C5 => "C5",
            Role::C6 => "C6",
            Role::C7 => "C7",
            Role::Hyoid => "hyoid",
            Role::Thyroid => "thyroid",
            Role::Cricoid => "cricoid",
            Role::Base => "base",
            Role::Sternocleidomastoid => "sternocleidomastoid",
            Role::Sternohyoid => "sternohyoid",
            Role::Thyrohyoid => "thyrohyoid",
            Role::Trapezius => "trapezius",
            Role::Skin => "skin",
            Role::IntervertebralDisc => "intervertebral-disc",
        }
    }

    /// What the role becomes in the model.
    pub fn kind(self) -> RoleKind {
        match self {
            Role::Sternocleidomastoid | Role::Sternohyoid | Role::Thyrohyoid | Role::Trapezius => {
                RoleKind::Muscle
            }
            Role::Skin => RoleKind::Skin,
            Role::IntervertebralDisc => RoleKind::Unused,
            _ => RoleKind::Rigid,
        }
    }

    /// Whether the role comes in a left and a right copy.
    pub fn is_paired(self) -> bool {
        self.kind() == RoleKind::Muscle
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Body side, in the subject's own frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The subject's left.
    Left,
    /// The subject's right.
    Right,
    /// A midline or whole structure.
    None,
}

impl Side {
    /// The name used in manifests.
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
            Side::None => "none",
        }
    }
}

/// Optional description of the data set.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnatomyInfo {
    /// Short name of the data set (`phantom`, `bodyparts3d-neck`, ...).
    #[serde(default)]
    pub name: String,
    /// Where the meshes come from.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub source: String,
    /// Attribution text that anything derived from these meshes must carry.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub attribution: String,
    /// Axis convention, in words (e.g. `+x left, +y posterior, +z superior`).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub axes: String,
}

/// One mesh file and what it is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshEntry {
    /// Path relative to the manifest's base directory.
    pub file: PathBuf,
    /// Which body it belongs to.
    pub role: Role,
    /// Which side.
    pub side: Side,
    /// Units the file is authored in.
    pub units: LengthUnit,
    /// Human-readable name (`Frontal bone`, `descending part of left trapezius`).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub name: String,
    /// Only this group of the file is used (OBJ group, glTF mesh or node name).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub group: Option<String>,
    /// Which part of a multi-part muscle this is (`descending`, `transverse`, ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub part: Option<String>,
}

/// A role manifest: the data set description and its meshes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Data set description.
    #[serde(default)]
    pub anatomy: AnatomyInfo,
    /// The meshes, one `[[mesh]]` table each.
    #[serde(default)]
    pub mesh: Vec<MeshEntry>,
}

/// A body of the model: every manifest entry with one role and side.
#[derive(Clone, Debug, PartialEq)]
pub struct Body<'a> {
    /// The role.
    pub role: Role,
    /// The side.
    pub side: Side,
    /// The files that form it, in manifest order.
    pub meshes: Vec<&'a MeshEntry>,
}

impl Body<'_> {
    /// A stable identifier: the role, with `-left`/`-right` for paired roles
    /// (`sternohyoid-left`, `C3`).
    pub fn id(&self) -> String {
        match self.side {
            Side::None => self.role.name().to_string(),
            side => format!("{}-{}", self.role.name(), side.name()),
        }
    }
}

/// Why a manifest could not be used. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The manifest file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The TOML is malformed or does not follow the schema.
    #[error("{}: {message}", path.display())]
    Syntax {
        /// The manifest file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The manifest is well-formed but inconsistent.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The manifest file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl Manifest {
    /// Parses a manifest from TOML text; `path` is only used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Manifest, ManifestError> {
        let manifest: Manifest = toml::from_str(text).map_err(|e| ManifestError::Syntax {
            path: path.to_path_buf(),
            message: e.to_string().trim_end().trim_end_matches('.').to_string(),
        })?;
        manifest.validate(path)?;
        Ok(manifest)
    }

    /// Reads and parses the manifest at `path`.
    pub fn load(path: &Path) -> Result<Manifest, ManifestError> {
        let text = std::fs::read_to_string(path).map_err(|source| ManifestError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Serializes the manifest as TOML.
    pub fn to_toml(&self) -> String {
        // Serializing plain data with string keys cannot fail.
        toml::to_string(self).unwrap_or_default()
    }

    fn validate(&self, path: &Path) -> Result<(), ManifestError> {
        let invalid = |message: String| ManifestError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        if self.mesh.is_empty() {
            return Err(invalid("no [[mesh]] entries".into()));
        }
        let mut seen = BTreeMap::new();
        for (i, m) in self.mesh.iter().enumerate() {
            if m.file.as_os_str().is_empty() {
                return Err(invalid(format!("mesh {} has an empty file name", i + 1)));
            }
            if m.file.is_absolute() {
                return Err(invalid(format!(
                    "mesh {} ({}): file must be relative to the manifest",
                    i + 1,
                    m.file.display()
                )));
            }
            if let Some(j) = seen.insert((&m.file, &m.group), i) {
                return Err(invalid(format!(
                    "{} is listed twice (meshes {} and {})",
                    m.file.display(),
                    j + 1,
                    i + 1
                )));
            }
            if m.role.is_paired() && m.side == Side::None {
                return Err(invalid(format!(
                    "{}: role {} needs side left or right",
                    m.file.display(),
                    m.role
                )));
            }
        }
        Ok(())
    }

    /// The bodies: entries grouped by role and side, in [`Role::ALL`] order, then left before
    /// right.
    pub fn bodies(&self) -> Vec<Body<'_>> {
        let mut map: BTreeMap<(Role, Side), Vec<&MeshEntry>> = BTreeMap::new();
        for m in &self.mesh {
            map.entry((m.role, m.side)).or_default().push(m);
        }
        map.into_iter()
            .map(|((role, side), meshes)| Body { role, side, meshes })
            .collect()
    }

    /// The entries with this role (any side).
    pub fn with_role(&self, role: Role) -> impl Iterator<Item = &MeshEntry> {
        self.mesh.iter().filter(move |m| m.role == role)
    }
}

/// A manifest together with the directory its file names are relative to.
#[derive(Clone, Debug, PartialEq)]
pub struct Anatomy {
    /// The manifest.
    pub manifest: Manifest,
    /// Directory that `file` entries are relative to.
    pub base_dir: PathBuf,
    /// Where the manifest came from (a file, or the embedded BodyParts3D manifest).
    pub manifest_origin: String,
}

/// The BodyParts3D + MakeHuman role manifest the project authors (`data/bodyparts3d.toml`);
/// its file names are relative to `<anatomy>/bodyparts3d/obj`.
pub const BODYPARTS3D_MANIFEST: &str = include_str!("../../../data/bodyparts3d.toml");

impl Anatomy {
    /// Finds the anatomy in `dir`: `dir/manifest.toml` when it exists (e.g. a phantom or a
    /// rigger's own character), else the embedded BodyParts3D manifest when `dir` holds
    /// `bodyparts3d/obj` (the layout of `../shared/anatomy`).
    pub fn open(dir: &Path) -> Result<Anatomy, ManifestError> {
        let own = dir.join("manifest.toml");
        if own.is_file() {
            return Ok(Anatomy {
                manifest: Manifest::load(&own)?,
                base_dir: dir.to_path_buf(),
                manifest_origin: own.display().to_string(),
            });
        }
        let obj = dir.join("bodyparts3d/obj");
        if obj.is_dir() {
            let origin = "data/bodyparts3d.toml (embedded)";
            return Ok(Anatomy {
                manifest: Manifest::parse(BODYPARTS3D_MANIFEST, Path::new(origin))?,
                base_dir: obj,
                manifest_origin: origin.to_string(),
            });
        }
        Err(ManifestError::Invalid {
            path: dir.to_path_buf(),
            message: "not an anatomy directory: it has neither manifest.toml nor bodyparts3d/obj"
                .into(),
        })
    }

    /// The absolute path of an entry's file.
    pub fn path_of(&self, entry: &MeshEntry) -> PathBuf {
        self.base_dir.join(&entry.file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = r#"
        [anatomy]
        name = "test"

        [[mesh]]
        file = "a.obj"
        role = "skull"
        side = "none"
        units = "mm"

        [[mesh]]
        file = "b.obj"
        role = "skull"
        side = "none"
        units = "mm"

        [[mesh]]
        file = "scm_l.obj"
        role = "sternocleidomastoid"
        side = "left"
        units = "mm"
    "#;

    #[test]
    fn entries_with_one_role_form_one_body() {
        let m = Manifest::parse(SMALL, Path::new("t.toml")).unwrap();
        let bodies = m.bodies();
        assert_eq!(bodies.len(), 2);
        assert_eq!(bodies[0].id(), "skull");
        assert_eq!(bodies[0].meshes.len(), 2);
        assert_eq!(bodies[1].id(), "sternocleidomastoid-left");
    }

    #[test]
    fn round_trips_through_toml() {
        let m = Manifest::parse(SMALL, Path::new("t.toml")).unwrap();
        let again = Manifest::parse(&m.to_toml(), Path::new("t.toml")).unwrap();
        assert_eq!(m, again);
    }

    #[test]
    fn unknown_role_is_an_error_naming_the_file() {
        let bad = SMALL.replace("role = \"skull\"", "role = \"skul\"");
        let err = Manifest::parse(&bad, Path::new("x/manifest.toml")).unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("x/manifest.toml:"), "{msg}");
        assert!(msg.contains("skul"), "{msg}");
    }

    #[test]
    fn paired_role_without_side_is_rejected() {
        let bad = SMALL.replace("side = \"left\"", "side = \"none\"");
        let err = Manifest::parse(&bad, Path::new("m.toml")).unwrap_err();
        assert!(
            err.to_string().contains("needs side left or right"),
            "{err}"
        );
    }

    #[test]
    fn duplicate_file_is_rejected() {
        let bad = SMALL.replace("b.obj", "a.obj");
        assert!(Manifest::parse(&bad, Path::new("m.toml")).is_err());
    }

    #[test]
    fn embedded_bodyparts3d_manifest_covers_every_role_of_the_model() {
        let m = Manifest::parse(BODYPARTS3D_MANIFEST, Path::new("bodyparts3d.toml")).unwrap();
        for role in Role::ALL {
            assert!(
                m.with_role(role).next().is_some(),
                "no mesh for role {role}"
            );
        }
        assert_eq!(m.with_role(Role::Skull).count(), 21);
        assert_eq!(m.with_role(Role::Base).count(), 24);
        assert_eq!(m.with_role(Role::Skin).count(), 1);
    }
}
