//! Stage 5, measurements: Born–Huang stresses (thesis Eq. 2.8) split into elastic and viscous
//! parts, pressure, contact numbers with and without rattlers, elastic energy.
//!
//! Sign convention (Cauchy, tension positive): σ_ab = −(1/V) Σ_contacts r_a f_b, with r = r_j − r_i
//! the bond from the lower to the higher index and f the force on j from i. With flow along y
//! and gradient along x, σ_xy = −(1/V) Σ r_x f_y is the shear stress that drives the flow and
//! comes out positive for γ̇ > 0; the pressure p = −(σ_xx + σ_yy)/2 is positive under
//! compression. An affine flow gives σᵛ_xy = b·γ̇·Σ r_x²/V. The thesis' 1/(2V) sums over ordered
//! pairs, ours over contacts: the same number. In the mean-field model the viscous force acts on
//! the background fluid, not across contacts, so σᵛ is zero by construction there.

use crate::contacts::Contacts;
use serde::{Deserialize, Serialize};

pub use durian_contract::Column;

/// One sample of the time series.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Step index at which the sample was taken.
    pub step: u64,
    /// Time (b/k).
    pub time: f64,
    /// Accumulated strain γ̇t.
    pub strain: f64,
    /// Elastic stress σᵉ (xx, xy, yx, yy).
    pub sigma_e: [f64; 4],
    /// Viscous stress σᵛ (xx, xy, yx, yy).
    pub sigma_v: [f64; 4],
    /// Elastic pressure.
    pub pressure_e: f64,
    /// Viscous pressure.
    pub pressure_v: f64,
    /// Elastic energy per bubble.
    pub energy: f64,
    /// Number of contacts.
    pub contacts: u64,
    /// Contact number 2Z/N.
    pub z: f64,
    /// Contact number of the non-rattler backbone (0 when there is none).
    pub z_nr: f64,
    /// Number of rattlers (bubbles left after removing those with fewer than 3 contacts).
    pub rattlers: u64,
    /// CG iterations of the sampled step's solve.
    pub solver_iterations: u32,
    /// Relative force-balance residual of the sampled step's solve.
    pub solver_residual: f64,
}

impl Sample {
    /// Columns of `series.parquet`, in the order of [`Sample::values`].
    pub const COLUMNS: &'static [Column] = durian_contract::SERIES_COLUMNS;

    /// The sample as one row of f64 in [`Sample::COLUMNS`] order.
    pub fn values(&self) -> Vec<f64> {
        let s = &self.sigma_e;
        let v = &self.sigma_v;
        vec![
            self.step as f64,
            self.time,
            self.strain,
            s[0],
            s[1],
            s[2],
            s[3],
            v[0],
            v[1],
            v[2],
            v[3],
            self.pressure_e,
            self.pressure_v,
            self.energy,
            self.contacts as f64,
            self.z,
            self.z_nr,
            self.rattlers as f64,
            self.solver_iterations as f64,
            self.solver_residual,
        ]
    }
}

/// Elastic and viscous Born–Huang stresses, [xx, xy, yx, yy] each.
///
/// `ux`, `uy` are non-affine velocities; the Lees–Edwards image velocity enters through the
/// affine part of Δv, γ̇·r_x along y, which holds for images as for interior pairs.
pub fn stresses(
    c: &Contacts,
    k: f64,
    ux: &[f64],
    uy: &[f64],
    shear_rate: f64,
    area: f64,
) -> ([f64; 4], [f64; 4]) {
    let mut se = [0.0; 4];
    let mut sv = [0.0; 4];
    for q in 0..c.len() {
        let (i, j) = (c.i[q] as usize, c.j[q] as usize);
        let (rx, ry) = (c.rx[q], c.ry[q]);
        let f = k * c.delta[q];
        let (fx, fy) = (f * c.nx[q], f * c.ny[q]);
        se[0] += rx * fx;
        se[1] += rx * fy;
        se[2] += ry * fx;
        se[3] += ry * fy;
        let dvx = ux[j] - ux[i];
        let dvy = uy[j] - uy[i] + shear_rate * rx;
        let (gx, gy) = (-c.b[q] * dvx, -c.b[q] * dvy);
        sv[0] += rx * gx;
        sv[1] += rx * gy;
        sv[2] += ry * gx;
        sv[3] += ry * gy;
    }
    for a in 0..4 {
        se[a] *= -1.0 / area;
        sv[a] *= -1.0 / area;
    }
    (se, sv)
}

/// Counts rattlers by iteratively removing bubbles with fewer than 3 contacts (d + 1 in 2D);
/// returns (rattlers, contacts among the rest). `count` and `alive` are scratch of length N.
pub fn rattlers(c: &Contacts, count: &mut [u32], alive: &mut [bool]) -> (usize, usize) {
    alive.fill(true);
    loop {
        count.fill(0);
        let mut z_alive = 0;
        for q in 0..c.len() {
            let (i, j) = (c.i[q] as usize, c.j[q] as usize);
            if alive[i] && alive[j] {
                count[i] += 1;
                count[j] += 1;
                z_alive += 1;
            }
        }
        let mut died = false;
        for (a, &n) in alive.iter_mut().zip(count.iter()) {
            if *a && n < 3 {
                *a = false;
                died = true;
            }
        }
        if !died {
            let dead = alive.iter().filter(|a| !**a).count();
            return (dead, z_alive);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn network(pairs: &[(u32, u32)]) -> Contacts {
        let mut c = Contacts::default();
        for &(i, j) in pairs {
            c.i.push(i);
            c.j.push(j);
        }
        c
    }

    #[test]
    fn rattler_removal_is_iterative() {
        // A K4 (every bubble has 3 contacts) plus a chain 3-4-5 hanging off it: 4 and 5 go,
        // and removing them leaves the K4 intact.
        let c = network(&[
            (0, 1),
            (0, 2),
            (0, 3),
            (1, 2),
            (1, 3),
            (2, 3),
            (3, 4),
            (4, 5),
        ]);
        let mut count = vec![0; 7];
        let mut alive = vec![true; 7];
        let (dead, z) = rattlers(&c, &mut count, &mut alive);
        assert_eq!(dead, 3, "bubbles 4, 5 and the isolated 6");
        assert_eq!(z, 6);
        // A triangle alone: every bubble has 2 contacts, all are rattlers.
        let c = network(&[(0, 1), (1, 2), (0, 2)]);
        let (dead, z) = rattlers(&c, &mut count[..3], &mut alive[..3]);
        assert_eq!((dead, z), (3, 0));
    }
}
