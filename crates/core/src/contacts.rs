//! Stage 2, contacts and forces: which Verlet pairs overlap, their geometry, and the harmonic
//! elastic force kδ (thesis Eq. 2.1) summed per bubble.
//!
//! Contacts are kept in the Verlet list's sorted order (i < j), one struct of arrays; the bond
//! vector points from the lower to the higher index, as in the thesis' contact matrix C.

use crate::geometry::{LeesEdwardsBox, Separation};
use crate::neighbours::VerletList;

/// The current contact network, as arrays indexed by contact.
#[derive(Debug, Default, Clone)]
pub struct Contacts {
    /// Lower bubble index.
    pub i: Vec<u32>,
    /// Higher bubble index.
    pub j: Vec<u32>,
    /// Bond vector r_j − r_i, x (minimum image).
    pub rx: Vec<f64>,
    /// Bond vector r_j − r_i, y.
    pub ry: Vec<f64>,
    /// Unit normal along the bond, x.
    pub nx: Vec<f64>,
    /// Unit normal along the bond, y.
    pub ny: Vec<f64>,
    /// Centre distance d.
    pub d: Vec<f64>,
    /// Overlap δ = rᵢ + rⱼ − d > 0.
    pub delta: Vec<f64>,
    /// Drag coefficient b_ij of the contact.
    pub b: Vec<f64>,
    /// Index of the contact's pair in the Verlet list (its slot in the solver's pattern).
    pub pair: Vec<u32>,
}

impl Contacts {
    /// Number of contacts.
    pub fn len(&self) -> usize {
        self.i.len()
    }

    /// Whether there is no contact.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }

    /// Empties every array (capacity kept).
    pub fn clear(&mut self) {
        self.i.clear();
        self.j.clear();
        self.rx.clear();
        self.ry.clear();
        self.nx.clear();
        self.ny.clear();
        self.d.clear();
        self.delta.clear();
        self.b.clear();
        self.pair.clear();
    }
}

/// Finds the contacts among the Verlet pairs and writes elastic forces `fx`, `fy` per bubble.
///
/// `drag` maps an overlap to the contact's drag coefficient (constant b for the Durian model).
/// Coincident centres (d = 0) have no direction; the force then acts along +x on the higher
/// index, an arbitrary but deterministic choice that separates them.
#[allow(clippy::too_many_arguments)]
pub fn find_contacts(
    bx: &LeesEdwardsBox,
    x: &[f64],
    y: &[f64],
    r: &[f64],
    k: f64,
    drag: impl Fn(f64) -> f64,
    verlet: &VerletList,
    out: &mut Contacts,
    fx: &mut [f64],
    fy: &mut [f64],
) {
    out.clear();
    fx.fill(0.0);
    fy.fill(0.0);
    let (pi, pj) = (&verlet.pi[..], &verlet.pj[..]);
    for p in 0..pi.len() {
        let i = pi[p] as usize;
        let j = pj[p] as usize;
        let (xi, yi, xj, yj) = (x[i], y[i], x[j], y[j]);
        let reach = r[i] + r[j];
        let s = bx.separation(xi, yi, xj, yj);
        let d2 = s.dx * s.dx + s.dy * s.dy;
        if d2 >= reach * reach {
            continue;
        }
        let d = d2.sqrt();
        let delta = reach - d;
        push_contact(out, fx, fy, (i, j, p as u32), &s, d, delta, k, drag(delta));
    }
}

/// Appends the contact `(i, j, pair)` at separation `s`, distance `d` and overlap `delta`, with
/// drag `b`, and adds its elastic force k·δ along the bond to both bubbles.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn push_contact(
    out: &mut Contacts,
    fx: &mut [f64],
    fy: &mut [f64],
    (i, j, pair): (usize, usize, u32),
    s: &Separation,
    d: f64,
    delta: f64,
    k: f64,
    b: f64,
) {
    let (nx, ny) = if d > 0.0 {
        let inv = 1.0 / d;
        (s.dx * inv, s.dy * inv)
    } else {
        (1.0, 0.0)
    };
    let f = k * delta;
    let (gx, gy) = (f * nx, f * ny);
    fx[j] += gx;
    fy[j] += gy;
    fx[i] -= gx;
    fy[i] -= gy;
    out.i.push(i as u32);
    out.j.push(j as u32);
    out.rx.push(s.dx);
    out.ry.push(s.dy);
    out.nx.push(nx);
    out.ny.push(ny);
    out.d.push(d);
    out.delta.push(delta);
    out.b.push(b);
    out.pair.push(pair);
}

/// The contacts of the given Verlet pairs (indices into the list, ascending), whether they
/// touch or not, with forces `fx`, `fy` per bubble from the linear extension of the force law:
/// a pair at a gap (δ < 0) attracts with k·δ. This is the linearization point of a backward
/// Euler step whose contact set is the one at the end of the step: a contact formed during the
/// step acts over all of it, and its overlap at the end is kδ + k·n·(Δrⱼ − Δrᵢ).
#[allow(clippy::too_many_arguments)]
pub fn pair_contacts(
    bx: &LeesEdwardsBox,
    x: &[f64],
    y: &[f64],
    r: &[f64],
    k: f64,
    drag: impl Fn(f64) -> f64,
    verlet: &VerletList,
    pairs: &[u32],
    out: &mut Contacts,
    fx: &mut [f64],
    fy: &mut [f64],
) {
    out.clear();
    fx.fill(0.0);
    fy.fill(0.0);
    for &p in pairs {
        let i = verlet.pi[p as usize] as usize;
        let j = verlet.pj[p as usize] as usize;
        let s = bx.separation(x[i], y[i], x[j], y[j]);
        let d = (s.dx * s.dx + s.dy * s.dy).sqrt();
        let delta = r[i] + r[j] - d;
        push_contact(
            out,
            fx,
            fy,
            (i, j, p),
            &s,
            d,
            delta,
            k,
            drag(delta.max(0.0)),
        );
    }
}
