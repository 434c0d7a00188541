//! The periodic box with Lees–Edwards images: flow along y, gradient along x (thesis Fig. 2.2).
//!
//! The image of a bubble one box to the right (x + Lₓ) sits at y + `offset` and moves with an
//! extra velocity γ̇·Lₓ along y. `offset` is kept in [0, L_y), so the arithmetic is as exact at
//! strain 10⁶ as at strain 0; the total strain is tracked separately.

use serde::{Deserialize, Serialize};

/// Box dimensions and the accumulated Lees–Edwards offset.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LeesEdwardsBox {
    /// Width along the gradient direction x.
    pub lx: f64,
    /// Height along the flow direction y.
    pub ly: f64,
    /// y-shift of the image at x + Lₓ, in [0, L_y).
    pub offset: f64,
}

/// Minimum-image separation from bubble i to bubble j.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Separation {
    /// x-component of r_j − r_i (image of j nearest to i).
    pub dx: f64,
    /// y-component of r_j − r_i.
    pub dy: f64,
    /// Which x-image of j was taken: r_j + shift·(Lₓ, offset). Its velocity gains shift·γ̇Lₓ in y.
    pub shift: i32,
}

impl LeesEdwardsBox {
    /// A box with zero offset.
    pub fn new(lx: f64, ly: f64) -> Self {
        LeesEdwardsBox {
            lx,
            ly,
            offset: 0.0,
        }
    }

    /// Area (the 2D "volume" of the Born–Huang sums).
    pub fn area(&self) -> f64 {
        self.lx * self.ly
    }

    /// Minimum-image vector from (xi, yi) to (xj, yj), both inside the box.
    ///
    /// Exact for any pair closer than half the smaller box side, which every contact is (the
    /// scene refuses boxes under four large radii). Both points must lie inside the box.
    #[inline]
    pub fn separation(&self, xi: f64, yi: f64, xj: f64, yj: f64) -> Separation {
        // Both points lie in the box, so |dx| < lx and one comparison finds the image; this
        // avoids a division and a round per pair in the hottest loop of the step.
        let mut dx = xj - xi;
        let mut dy = yj - yi;
        let half = 0.5 * self.lx;
        let shift = if dx > half {
            -1
        } else if dx < -half {
            1
        } else {
            0
        };
        let sf = shift as f64;
        dx += sf * self.lx;
        dy += sf * self.offset;
        // After the shift |dy| < 2·ly: at most two corrections.
        let hy = 0.5 * self.ly;
        while dy > hy {
            dy -= self.ly;
        }
        while dy < -hy {
            dy += self.ly;
        }
        Separation { dx, dy, shift }
    }

    /// Advances the offset by the strain increment `dgamma` (offset grows by dγ·Lₓ).
    pub fn shear(&mut self, dgamma: f64) {
        self.offset = wrap(self.offset + dgamma * self.lx, self.ly);
    }

    /// Sets the offset from a total strain, for loading a configuration.
    pub fn set_strain(&mut self, strain: f64) {
        self.offset = wrap((strain * self.lx) % self.ly, self.ly);
    }

    /// Wraps a position into the primary box. Crossing x shifts y by the offset, so the bubble
    /// reappears where its image was; returns the number of x-boxes crossed (for velocities).
    #[inline]
    pub fn wrap_position(&self, x: &mut f64, y: &mut f64) -> i32 {
        // Almost every bubble stays inside in a step; the floor and fmod below are library
        // calls on baseline x86-64, so skipping them is most of this function's cost. Same bits:
        // for 0 ≤ x < lx the floor is 0, and `wrap` returns y itself for 0 ≤ y < ly.
        if (0.0..self.lx).contains(x) && (0.0..self.ly).contains(y) {
            return 0;
        }
        let nx = (*x / self.lx).floor();
        let mut crossed = 0;
        if nx != 0.0 {
            *x -= nx * self.lx;
            *y -= nx * self.offset;
            crossed = nx as i32;
            // Rounding can leave x == lx exactly.
            if *x >= self.lx {
                *x -= self.lx;
                *y -= self.offset;
                crossed += 1;
            }
        }
        *y = wrap(*y, self.ly);
        crossed
    }
}

/// `v` modulo `l` in [0, l). `%` is exact in IEEE arithmetic, so this holds for any finite `v`
/// (an offset left from 10²⁸⁵ strain units included), unlike `v − floor(v/l)·l`.
#[inline]
pub fn wrap(v: f64, l: f64) -> f64 {
    let mut w = v % l;
    if w < 0.0 {
        w += l;
    }
    // A tiny negative remainder plus l can round to l itself.
    if w >= l {
        w -= l;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_across_x_boundary_is_shifted_by_offset() {
        let mut b = LeesEdwardsBox::new(10.0, 8.0);
        b.offset = 3.0;
        // j at x = 0.5 seen from i at x = 9.5: the image at x = 10.5 sits at y_j + offset.
        let s = b.separation(9.5, 1.0, 0.5, 2.0);
        assert_eq!(s.shift, 1);
        assert!((s.dx - 1.0).abs() < 1e-12);
        // y: 2 + 3 − 1 = 4 → wrapped into [-4, 4): −4 or 4 are both at half box; pick a clearer case.
        let s = b.separation(9.5, 1.0, 0.5, 0.0);
        assert!((s.dy - 2.0).abs() < 1e-12, "{s:?}");
        // Symmetry: separation j→i is the negation.
        let t = b.separation(0.5, 0.0, 9.5, 1.0);
        assert_eq!(t.shift, -1);
        assert!((t.dx + s.dx).abs() < 1e-12 && (t.dy + s.dy).abs() < 1e-12);
    }

    #[test]
    fn wrap_is_in_range_for_any_finite_value() {
        for v in [
            8.626759339991453e285,
            -1e300,
            -1e-300,
            1e-17,
            -0.0,
            12.0,
            -12.0,
            11.999999999999998,
        ] {
            let w = wrap(v, 12.0);
            assert!((0.0..12.0).contains(&w), "wrap({v}) = {w}");
        }
    }

    #[test]
    fn wrapping_keeps_huge_strain_exact() {
        let mut b = LeesEdwardsBox::new(10.0, 8.0);
        b.set_strain(1e6 * 10.0 + 0.25);
        assert!(b.offset >= 0.0 && b.offset < 8.0);
        let mut x = 10.0;
        let mut y = 7.999;
        let crossed = b.wrap_position(&mut x, &mut y);
        assert_eq!(crossed, 1);
        assert!((0.0..10.0).contains(&x) && (0.0..8.0).contains(&y));
    }
}
