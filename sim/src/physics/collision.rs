//! Narrow-phase collision for the planar engine: capsule–plane and capsule–capsule, as
//! MuJoCo's `mjc_PlaneCapsule` and `mjc_CapsuleCapsule` (general, non-parallel case) compute
//! them, plus the contact parameter mixing of `mj_contactParam`.

use super::model::{GeomShape, Model};
use super::spatial::rot_sc;

/// One contact point between two geoms (MuJoCo's `mjContact`, planar).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Contact {
    /// First geom (the plane for plane contacts); the normal points from it to `geom2`.
    pub geom1: usize,
    /// Second geom.
    pub geom2: usize,
    /// Signed distance between the surfaces (m), negative in penetration.
    pub dist: f64,
    /// Contact point `[x, z]`, midway between the surfaces.
    pub pos: [f64; 2],
    /// Unit normal `[x, z]`, from geom1 to geom2.
    pub normal: [f64; 2],
    /// In-plane unit tangent `[x, z]` (the out-of-plane tangent has a zero Jacobian).
    pub tangent: [f64; 2],
    /// 1 (frictionless) or 3 (sliding friction).
    pub dim: u32,
    /// Sliding friction coefficient.
    pub mu: f64,
    /// Mixed `solref`.
    pub solref: [f64; 2],
    /// Mixed `solimp`.
    pub solimp: [f64; 5],
    /// Distance below which the contact is active, `margin1 + margin2` (m).
    pub margin: f64,
    /// Identity across calls: `2·pair index + end` (for warm starts).
    pub key: usize,
}

/// Geom pairs that may collide: different bodies, contype/conaffinity compatible, not
/// parent and child (unless the parent is the world), and of a supported shape pair.
pub(crate) fn candidate_pairs(m: &Model) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for g1 in 0..m.geoms.len() {
        for g2 in g1 + 1..m.geoms.len() {
            let (a, b) = (&m.geoms[g1], &m.geoms[g2]);
            if a.body == b.body {
                continue;
            }
            if (a.contype & b.conaffinity) == 0 && (b.contype & a.conaffinity) == 0 {
                continue;
            }
            let (pa, pb) = (m.bodies[a.body].parent, m.bodies[b.body].parent);
            if a.body != 0 && b.body != 0 && (pa == b.body || pb == a.body) {
                continue;
            }
            match (a.shape, b.shape) {
                (GeomShape::Plane, GeomShape::Plane) => continue,
                (GeomShape::Capsule { .. }, GeomShape::Plane) => pairs.push((g2, g1)),
                _ => pairs.push((g1, g2)),
            }
        }
    }
    pairs
}

/// Most contacts a pair can produce.
pub(crate) const MAX_CONTACTS_PER_PAIR: usize = 2;

/// Constraint rows one contact of dimensionality `dim` takes: 1 without friction, else 3
/// (the two in-plane pyramid edges and the merged out-of-plane pair; see `constraint`).
pub(crate) fn contact_rows(dim: u32) -> usize {
    if dim == 1 {
        1
    } else {
        3
    }
}

/// World centre and half-axis vector of a capsule geom.
fn capsule_world(
    m: &Model,
    xpos: &[[f64; 2]],
    xsincos: &[(f64, f64)],
    g: usize,
) -> ([f64; 2], [f64; 2], f64, f64) {
    let geom = &m.geoms[g];
    let b = geom.body;
    let GeomShape::Capsule {
        radius,
        half_length,
    } = geom.shape
    else {
        unreachable!("capsule_world called on a non-capsule geom");
    };
    let off = rot_sc(xsincos[b], geom.pos);
    let c = [xpos[b][0] + off[0], xpos[b][1] + off[1]];
    let ax = rot_sc(xsincos[b], geom.axis);
    (
        c,
        [ax[0] * half_length, ax[1] * half_length],
        radius,
        half_length,
    )
}

/// The contact parameters of a pair (MuJoCo's `mj_contactParam`), geometry left zero.
pub(crate) fn params(m: &Model, g1: usize, g2: usize) -> Contact {
    let (a, b) = (&m.geoms[g1], &m.geoms[g2]);
    let mut solref = [0.0; 2];
    let mut solimp = [0.0; 5];
    // Equal solmix (the default, the only one supported): plain averages.
    for k in 0..2 {
        solref[k] = if a.solref[0] > 0.0 && b.solref[0] > 0.0 {
            0.5 * (a.solref[k] + b.solref[k])
        } else {
            a.solref[k].min(b.solref[k])
        };
    }
    for k in 0..5 {
        solimp[k] = 0.5 * (a.solimp[k] + b.solimp[k]);
    }
    Contact {
        geom1: g1,
        geom2: g2,
        dim: a.condim.max(b.condim),
        mu: a.friction[0].max(b.friction[0]),
        solref,
        solimp,
        margin: a.margin + b.margin,
        ..Contact::default()
    }
}

/// Finds all contacts (after kinematics) into `out`; returns how many. `pairs` holds each
/// candidate pair's [`params`] (its geoms in `geom1`, `geom2`).
pub(crate) fn collide(
    m: &Model,
    xpos: &[[f64; 2]],
    xsincos: &[(f64, f64)],
    pairs: &[Contact],
    out: &mut [Contact],
) -> usize {
    let mut n = 0;
    for (pi, proto) in pairs.iter().enumerate() {
        let (g1, g2, proto) = (proto.geom1, proto.geom2, *proto);
        match m.geoms[g1].shape {
            GeomShape::Plane => {
                let (c, seg, r, _) = capsule_world(m, xpos, xsincos, g2);
                for (end, sign) in [(0, 1.0), (1, -1.0)] {
                    let p = [c[0] + sign * seg[0], c[1] + sign * seg[1]];
                    let dist = p[1] - r;
                    if dist > proto.margin {
                        continue;
                    }
                    out[n] = Contact {
                        dist,
                        pos: [p[0], p[1] - (dist / 2.0 + r)],
                        normal: [0.0, 1.0],
                        tangent: [1.0, 0.0],
                        key: 2 * pi + end,
                        ..proto
                    };
                    n += 1;
                }
            }
            GeomShape::Capsule { .. } => {
                let (c1, a1, r1, h1) = capsule_world(m, xpos, xsincos, g1);
                let (c2, a2, r2, h2) = capsule_world(m, xpos, xsincos, g2);
                let dif = [c1[0] - c2[0], c1[1] - c2[1]];
                // Too far apart to touch: the surfaces are at least |dif| − h1 − h2 − r1 − r2
                // apart (with a slack far above rounding, so no touching pair is skipped).
                let reach = h1 + h2 + r1 + r2 + proto.margin + 1e-9;
                if dif[0] * dif[0] + dif[1] * dif[1] > reach * reach {
                    continue;
                }
                let ma = a1[0] * a1[0] + a1[1] * a1[1];
                let mb = -(a1[0] * a2[0] + a1[1] * a2[1]);
                let mc = a2[0] * a2[0] + a2[1] * a2[1];
                let u = -(a1[0] * dif[0] + a1[1] * dif[1]);
                let v = a2[0] * dif[0] + a2[1] * dif[1];
                let det = ma * mc - mb * mb;
                let (mut x1, mut x2);
                if det.abs() >= 1e-15 {
                    x1 = (mc * u - mb * v) / det;
                    x2 = (ma * v - mb * u) / det;
                } else {
                    // Parallel: closest points of the overlap's middle (MuJoCo makes two
                    // contacts here; see the module docs of `constraint`).
                    x1 = 0.0;
                    x2 = (v - mb * x1) / mc;
                }
                if x1 > 1.0 {
                    x1 = 1.0;
                    x2 = (v - mb) / mc;
                } else if x1 < -1.0 {
                    x1 = -1.0;
                    x2 = (v + mb) / mc;
                }
                if x2 > 1.0 {
                    x2 = 1.0;
                    x1 = ((u - mb) / ma).clamp(-1.0, 1.0);
                } else if x2 < -1.0 {
                    x2 = -1.0;
                    x1 = ((u + mb) / ma).clamp(-1.0, 1.0);
                }
                let p1 = [c1[0] + a1[0] * x1, c1[1] + a1[1] * x1];
                let p2 = [c2[0] + a2[0] * x2, c2[1] + a2[1] * x2];
                let d = [p2[0] - p1[0], p2[1] - p1[1]];
                let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
                let dist = len - r1 - r2;
                if dist > proto.margin || len < 1e-15 {
                    continue;
                }
                let nrm = [d[0] / len, d[1] / len];
                let k = r1 + dist / 2.0;
                out[n] = Contact {
                    dist,
                    pos: [p1[0] + nrm[0] * k, p1[1] + nrm[1] * k],
                    normal: nrm,
                    tangent: [nrm[1], -nrm[0]],
                    key: 2 * pi,
                    ..proto
                };
                n += 1;
            }
        }
    }
    n
}
