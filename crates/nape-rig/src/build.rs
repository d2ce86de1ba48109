//! Assembling the rig: bodies and masses, joints, actuators, ligaments.

use std::time::Instant;

use nalgebra::{Matrix3, Vector3};
use nape_bind::{Body, CleanAnatomy};
use nape_fit::Rule;
use nape_manifest::{Role, RoleKind, Side};

use crate::error::RigError;
use crate::geometry::{
    FACING_REACH, Point, Solid, check_point, extreme, facing_pairs, mean_midpoint, settled,
};
use crate::mass::MassProperties;
use crate::tables::{
    ChildRegion, EndRule, JointKind, LimitSpec, MassSpec, PatchRegion, PivotRule, RigTables,
};
use crate::{
    Anchor, JointFrame, JointLimits, MotionShare, Rig, RigActuator, RigBody, RigJoint, RigLigament,
};

/// Relative tolerance of the inertia checks.
const INERTIA_REL: f64 = 1e-9;

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]])
}

struct Ctx<'a> {
    anatomy: &'a CleanAnatomy,
    tables: &'a RigTables,
    solids: Vec<Solid>,
    mid: f64,
}

impl Ctx<'_> {
    fn solid(&self, role: Role, needed_by: &str) -> Result<&Solid, RigError> {
        self.solids
            .iter()
            .find(|s| s.role == role)
            .ok_or_else(|| RigError::MissingRole {
                path: self.anatomy.manifest_path.clone(),
                role: role.name().to_string(),
                message: format!("the anatomy has no {role} body, which {needed_by} needs"),
            })
    }

    fn anchor(&self, s: &Solid, p: &Point) -> Anchor {
        Anchor {
            body: s.name.clone(),
            local: s.local(p),
            point: [p.x, p.y, p.z],
        }
    }
}

fn sign(side: Side) -> f64 {
    if side == Side::Right { -1.0 } else { 1.0 }
}

pub(crate) fn build(anatomy: &CleanAnatomy, tables: &RigTables) -> Result<Rig, RigError> {
    let rig = build_unvalidated(anatomy, tables)?;
    for j in &rig.joints {
        if let Some(c) = j.checks.iter().find(|c| c.required && !c.ok) {
            return Err(RigError::Joint {
                path: tables.files.joints.clone(),
                joint: j.name.clone(),
                message: format!(
                    "{} point {:?} is {:.1} mm from {} and {:.1} mm from {} (tolerance {:.1} mm, \
                     or between both within {:.1} mm)",
                    c.label,
                    c.point.map(|x| (x * 1e4).round() / 10.0),
                    c.parent_distance * 1e3,
                    j.parent,
                    c.child_distance * 1e3,
                    j.child,
                    tables.joints.tolerance * 1e3,
                    tables.joints.between_reach * 1e3
                ),
            });
        }
    }
    Ok(rig)
}

/// Builds the rig without refusing joints whose points fail the surface test (they are
/// marked in [`RigJoint::checks`]).
pub(crate) fn build_unvalidated(
    anatomy: &CleanAnatomy,
    tables: &RigTables,
) -> Result<Rig, RigError> {
    let clock = Instant::now();
    let mut solids = Vec::new();
    for b in anatomy.of_kind(RoleKind::Rigid) {
        let mass_err = |message: String| RigError::Mass {
            path: b.file.clone(),
            body: b.name.clone(),
            message,
        };
        let body = Body::rigid(&b.name, b.role, b.side, &b.surface).map_err(mass_err)?;
        let origin = Point::from(body.origin());
        solids.push(Solid {
            role: b.role,
            name: b.name.clone(),
            file: b.file.clone(),
            body,
            vertices: b.surface.positions.clone(),
            origin,
        });
    }
    let mut ctx = Ctx {
        anatomy,
        tables,
        solids,
        mid: 0.0,
    };
    ctx.mid =
        nape_fit::rules::midline(&anatomy.tissues()).ok_or_else(|| RigError::MissingRole {
            path: anatomy.manifest_path.clone(),
            role: "C1".into(),
            message: "the anatomy has no cervical vertebra (C1-C7) to find the midline".into(),
        })?;
    let bodies = bodies(&ctx)?;
    let joints = joints(&ctx)?;
    let actuators = actuators(&ctx)?;
    let ligaments = ligaments(&ctx)?;
    Ok(Rig {
        tables: tables.origin.clone(),
        anatomy: anatomy.manifest_path.display().to_string(),
        midline_x: ctx.mid,
        bodies,
        joints,
        actuators,
        ligaments,
        build_seconds: clock.elapsed().as_secs_f64(),
    })
}

fn bodies(ctx: &Ctx<'_>) -> Result<Vec<RigBody>, RigError> {
    let masses_path = &ctx.tables.files.masses;
    for s in &ctx.solids {
        if !ctx.tables.masses.iter().any(|e| e.roles.contains(&s.role)) {
            return Err(RigError::MissingRole {
                path: masses_path.clone(),
                role: s.role.name().to_string(),
                message: format!(
                    "no mass for role {} (body {} of the anatomy)",
                    s.role, s.name
                ),
            });
        }
    }
    let mut out = Vec::new();
    for s in &ctx.solids {
        let Some(entry) = ctx.tables.masses.iter().find(|e| e.roles.contains(&s.role)) else {
            continue;
        };
        let mass_err = |message: String| RigError::Mass {
            path: s.file.clone(),
            body: s.name.clone(),
            message,
        };
        let tris: Vec<[u32; 3]> = s.body.surface.triangles.clone();
        let own = MassProperties::volume_of(&s.body.surface.positions, &tris)
            .map_err(|e| mass_err(e.to_string()))?;
        let density = match entry.spec {
            MassSpec::Density(d) => d,
            MassSpec::Mass(m) => {
                let mut total = 0.0;
                for r in &entry.roles {
                    let o = ctx.solid(*r, &format!("the mass table entry of {}", s.role))?;
                    total += MassProperties::volume_of(
                        &o.body.surface.positions,
                        &o.body.surface.triangles,
                    )
                    .map_err(|e| RigError::Mass {
                        path: o.file.clone(),
                        body: o.name.clone(),
                        message: e.to_string(),
                    })?;
                }
                m / total
            }
        };
        // The surface is stored in the body frame: the centre of mass comes out relative to
        // the frame origin, and the inertia is about it with the anatomy axes.
        let p = MassProperties::with_mass(&s.body.surface.positions, &tris, density * own)
            .map_err(|e| mass_err(e.to_string()))?;
        if !(p.mass.is_finite() && p.mass > 0.0) {
            return Err(mass_err(format!("mass {} kg is not positive", p.mass)));
        }
        p.check(INERTIA_REL)
            .map_err(|m| mass_err(format!("{m} (from {})", masses_path.display())))?;
        out.push(RigBody {
            name: s.name.clone(),
            role: s.role.name().to_string(),
            motion: entry.motion,
            origin: arr(&s.origin.coords),
            mass: p.mass,
            volume: p.volume,
            density: p.density(),
            com: arr(&p.com.coords),
            inertia: rows(&p.inertia),
            principal_moments: p.principal_moments(),
            mass_estimate: entry.estimate,
            mass_source: entry.source.clone(),
        });
    }
    // Every role the table names must be in the anatomy.
    for e in &ctx.tables.masses {
        for r in &e.roles {
            ctx.solid(*r, &format!("{}", masses_path.display()))?;
        }
    }
    Ok(out)
}

/// The joint frame whose x axis is `x` (unit) and whose z is as close to the anatomy z as
/// that allows; identity when `x` is `None`.
fn frame_rotation(x: Option<Vector3<f64>>) -> Matrix3<f64> {
    let Some(x) = x else {
        return Matrix3::identity();
    };
    let y0 = Vector3::y();
    let y = (y0 - x * x.dot(&y0))
        .try_normalize(1e-12)
        .unwrap_or_else(|| x.cross(&Vector3::z()).normalize());
    let z = x.cross(&y);
    Matrix3::from_columns(&[x, y, z])
}

fn joints(ctx: &Ctx<'_>) -> Result<Vec<RigJoint>, RigError> {
    let t = &ctx.tables.joints;
    let path = &ctx.tables.files.joints;
    let mid = ctx.mid;
    // Shares of a head motion over the ball joints.
    let sums = t.joints.iter().fold([0.0; 3], |s, j| match j.limits {
        LimitSpec::Ball {
            flexion_extension,
            lateral_bending,
            axial_rotation,
        } => [
            s[0] + flexion_extension,
            s[1] + lateral_bending,
            s[2] + axial_rotation,
        ],
        LimitSpec::Revolute { .. } => s,
    });
    let mut out = Vec::new();
    for j in &t.joints {
        let what = format!("joint {}", j.name);
        let parent = ctx.solid(j.parent, &what)?;
        let child = ctx.solid(j.child, &what)?;
        let err = |message: String| RigError::Joint {
            path: path.clone(),
            joint: j.name.clone(),
            message,
        };
        let (pivot, axis, checks, npairs) = match j.pivot {
            PivotRule::FacingPatch {
                region,
                band,
                midline_reach,
            } => {
                let front = child.origin.y;
                let keep = |p: &Point| match region {
                    PatchRegion::All => true,
                    PatchRegion::AnteriorMidline => {
                        (p.x - mid).abs() <= midline_reach && p.y <= front
                    }
                };
                let pairs = facing_pairs(child, parent, &keep, &keep, band, FACING_REACH);
                let pivot = mean_midpoint(&pairs).ok_or_else(|| {
                    err(format!(
                        "no facing surfaces of {} and {} within {} mm in the {:?} region",
                        child.name,
                        parent.name,
                        FACING_REACH * 1e3,
                        region
                    ))
                })?;
                let pivot = settled(pivot, parent, child, t.tolerance, t.between_reach);
                let c = check_point("pivot", &pivot, parent, child, t.tolerance, t.between_reach);
                (pivot, None, vec![c], pairs.len())
            }
            PivotRule::Bilateral {
                band,
                lateral_min,
                child_region,
                condyle_depth,
            } => {
                let mut pts = Vec::new();
                let mut n = 0;
                for side in [Side::Left, Side::Right] {
                    let s = sign(side);
                    let lateral = move |p: &Point| s * (p.x - mid) >= lateral_min;
                    let top = child
                        .vertices
                        .iter()
                        .filter(|p| lateral(p) && p.y > child.origin.y)
                        .map(|p| p.z)
                        .fold(f64::NEG_INFINITY, f64::max);
                    let keep_child = |p: &Point| {
                        lateral(p)
                            && match child_region {
                                None => true,
                                Some(ChildRegion::Condyles) => {
                                    p.y > child.origin.y && p.z >= top - condyle_depth
                                }
                            }
                    };
                    let pairs =
                        facing_pairs(child, parent, &keep_child, &lateral, band, FACING_REACH);
                    let p = mean_midpoint(&pairs).ok_or_else(|| {
                        err(format!(
                            "no facing surfaces of {} and {} on the {} side within {} mm",
                            child.name,
                            parent.name,
                            side.name(),
                            FACING_REACH * 1e3
                        ))
                    })?;
                    n += pairs.len();
                    pts.push(p);
                }
                let [l, r] = [pts[0], pts[1]]
                    .map(|p| settled(p, parent, child, t.tolerance, t.between_reach));
                let axis = (l - r)
                    .try_normalize(1e-9)
                    .ok_or_else(|| err("the two side points coincide".into()))?;
                let pivot = nalgebra::center(&l, &r);
                let mut centre =
                    check_point("pivot", &pivot, parent, child, t.tolerance, t.between_reach);
                centre.required = false;
                let checks = vec![
                    check_point("left", &l, parent, child, t.tolerance, t.between_reach),
                    check_point("right", &r, parent, child, t.tolerance, t.between_reach),
                    centre,
                ];
                let axis = (j.kind == JointKind::Revolute).then_some(axis);
                (pivot, axis, checks, n)
            }
        };
        let rot = rows(&frame_rotation(axis));
        let limits = match j.limits {
            LimitSpec::Ball {
                flexion_extension,
                lateral_bending,
                axial_rotation,
            } => JointLimits::Ball {
                flexion: flexion_extension / 2.0,
                extension: flexion_extension / 2.0,
                lateral_bending,
                axial_rotation,
            },
            LimitSpec::Revolute { min, max } => JointLimits::Revolute { min, max },
        };
        let share = match j.limits {
            LimitSpec::Ball {
                flexion_extension,
                lateral_bending,
                axial_rotation,
            } => Some(MotionShare {
                flexion_extension: flexion_extension / sums[0],
                lateral_bending: lateral_bending / sums[1],
                axial_rotation: axial_rotation / sums[2],
            }),
            LimitSpec::Revolute { .. } => None,
        };
        out.push(RigJoint {
            name: j.name.clone(),
            kind: j.kind,
            parent: parent.name.clone(),
            child: child.name.clone(),
            pivot: [pivot.x, pivot.y, pivot.z],
            axis: axis.map(|a| arr(&a)),
            parent_frame: JointFrame {
                origin: parent.local(&pivot),
                rotation: rot,
            },
            child_frame: JointFrame {
                origin: child.local(&pivot),
                rotation: rot,
            },
            limits,
            share,
            checks,
            patch_pairs: npairs,
            limits_estimate: j.estimate,
            source: j.source.clone(),
        });
    }
    Ok(out)
}

fn actuators(ctx: &Ctx<'_>) -> Result<Vec<RigActuator>, RigError> {
    let table = &ctx.tables.actuators;
    let path = &ctx.tables.files.actuators;
    let tissues = ctx.anatomy.tissues();
    let mut mastoids: [Option<Point>; 2] = [None, None];
    let mut out = Vec::new();
    for a in &table.actuators {
        for &side in &a.sides {
            let item = format!("actuator {} ({})", a.name, side.name());
            let err = |message: String| RigError::Placement {
                path: path.clone(),
                item: item.clone(),
                message,
            };
            let mut mastoid = || -> Result<Point, RigError> {
                let k = usize::from(side == Side::Right);
                if let Some(p) = mastoids[k] {
                    return Ok(p);
                }
                let rule = if side == Side::Right {
                    Rule::MastoidRight
                } else {
                    Rule::MastoidLeft
                };
                let p = rule.find(&tissues).map_err(|e| err(e.to_string()))?.point;
                mastoids[k] = Some(p);
                Ok(p)
            };
            let mut place = |rule: &EndRule, end: &str| -> Result<Anchor, RigError> {
                let s = ctx.solid(rule.body, &item)?;
                let p = if rule.mastoid {
                    mastoid()?
                } else {
                    let sg = sign(side);
                    let near = match rule.near_mastoid {
                        Some(r) => Some((mastoid()?, r)),
                        None => None,
                    };
                    let (ylo, yhi) = s.y_range();
                    let keep = |p: &Point| {
                        let lat = sg * (p.x - ctx.mid);
                        rule.lateral.is_none_or(|[lo, hi]| lat >= lo && lat <= hi)
                            && rule.depth.is_none_or(|[lo, hi]| {
                                let f = (p.y - ylo) / (yhi - ylo).max(1e-12);
                                f >= lo && f <= hi
                            })
                            && near.is_none_or(|(c, r)| (p - c).norm() <= r)
                    };
                    let dir = Vector3::new(sg * rule.toward[0], rule.toward[1], rule.toward[2]);
                    extreme(&s.vertices, keep, &dir).ok_or_else(|| {
                        err(format!(
                            "no vertex of {} passes the {end} rule (lateral {:?} m, depth {:?}, near mastoid {:?} m)",
                            s.name, rule.lateral, rule.depth, rule.near_mastoid
                        ))
                    })?
                };
                Ok(ctx.anchor(s, &p))
            };
            let origin = place(&a.origin, "origin")?;
            let insertion = place(&a.insertion, "insertion")?;
            let l_o = (Vector3::from(origin.point) - Vector3::from(insertion.point)).norm();
            if !(l_o.is_finite() && l_o > 1e-4) {
                return Err(err(format!(
                    "its ends coincide (length {:.3} mm)",
                    l_o * 1e3
                )));
            }
            out.push(RigActuator {
                name: format!("{}-{}", a.name, side.name()),
                muscle: a.name.clone(),
                side,
                origin,
                insertion,
                f_o: a.f_o,
                l_o,
                l_max: l_o * table.l_max_ratio,
                gamma: a.gamma,
                tendon_ratio: a.tendon_ratio,
                damping: a.damping,
                source: a.source.clone(),
            });
        }
    }
    Ok(out)
}

fn ligaments(ctx: &Ctx<'_>) -> Result<Vec<RigLigament>, RigError> {
    let path = &ctx.tables.files.ligaments;
    let mut out = Vec::new();
    for l in &ctx.tables.ligaments {
        let item = format!("ligament {}", l.name);
        let err = |message: String| RigError::Placement {
            path: path.clone(),
            item: item.clone(),
            message,
        };
        let a = ctx.solid(l.a, &item)?;
        let b = ctx.solid(l.b, &item)?;
        let front = match l.b_anterior_of {
            Some(r) => ctx.solid(r, &item)?.y_range().0,
            None => f64::INFINITY,
        };
        let keep_b = |p: &Point| p.y < front;
        let pairs = facing_pairs(a, b, &|_| true, &keep_b, l.band, l.reach);
        if pairs.is_empty() {
            return Err(err(format!(
                "no facing surfaces of {} and {} within {} mm",
                a.name,
                b.name,
                l.reach * 1e3
            )));
        }
        let pick = |on_a: bool, dir: Vector3<f64>| {
            let pts = pairs.iter().map(|p| if on_a { &p.a } else { &p.b });
            extreme(pts, |_| true, &dir).unwrap_or(Point::origin())
        };
        let x = Vector3::x();
        let y = Vector3::y();
        // X in the frontal plane (left of a to right of b and back), then in the sagittal one.
        let strands = [
            ("lr", pick(true, x), pick(false, -x)),
            ("rl", pick(true, -x), pick(false, x)),
            ("ap", pick(true, -y), pick(false, y)),
            ("pa", pick(true, y), pick(false, -y)),
        ];
        let n = strands.len() as f64;
        for (tag, pa, pb) in strands {
            let rest = (pa - pb).norm();
            if !(rest.is_finite() && rest > 1e-4) {
                return Err(err(format!(
                    "strand {tag} has no length ({:.3} mm): the facing patches are a point",
                    rest * 1e3
                )));
            }
            out.push(RigLigament {
                name: format!("{}-{tag}", l.name),
                membrane: l.name.clone(),
                a: ctx.anchor(a, &pa),
                b: ctx.anchor(b, &pb),
                stiffness: l.stiffness / n,
                damping: l.damping / n,
                rest_length: rest,
                source: l.source.clone(),
            });
        }
    }
    Ok(out)
}
