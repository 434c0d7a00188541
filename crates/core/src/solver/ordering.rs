//! A fill-reducing ordering for the velocity factor: geometric nested dissection of the
//! Verlet-pair graph.
//!
//! Bubbles are split at the median of their wider coordinate extent; a minimum vertex cover of
//! the pairs across the cut (periodic images included, since the graph knows them) is the
//! separator, ordered after both halves, which are dissected in turn; small parts are ordered
//! by minimum degree. On these planar,
//! nearly uniform contact graphs this gives far less fill and fewer factorization flops than
//! minimum degree (AMD) from N ≈ 10⁴ on. Deterministic: ties break on the bubble index.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::amd;
use faer::sparse::SymbolicSparseColMatRef;

/// Subsets at most this large are ordered by minimum degree instead of dissected.
const LEAF: usize = 256;

/// Nested-dissection order of `n` bubbles at (`x`, `y`) joined by the pairs (`pi`, `pj`):
/// `order[k]` is the bubble eliminated k-th.
pub fn nested_dissection(x: &[f64], y: &[f64], pi: &[u32], pj: &[u32], order: &mut Vec<u32>) {
    let n = x.len();
    // Adjacency in compressed rows.
    let mut start = vec![0u32; n + 1];
    for (&a, &b) in pi.iter().zip(pj) {
        start[a as usize + 1] += 1;
        start[b as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut adj = vec![0u32; 2 * pi.len()];
    for (&a, &b) in pi.iter().zip(pj) {
        adj[fill[a as usize] as usize] = b;
        fill[a as usize] += 1;
        adj[fill[b as usize] as usize] = a;
        fill[b as usize] += 1;
    }
    let mut nd = Dissection {
        x,
        y,
        start: &start,
        adj: &adj,
        label: vec![0; n],
        local: vec![0; n],
        col_ptr: Vec::new(),
        row_idx: Vec::new(),
        perm: Vec::new(),
        perm_inv: Vec::new(),
        next_label: 1,
        order,
    };
    nd.order.clear();
    nd.order.reserve(n);
    let mut verts: Vec<u32> = (0..n as u32).collect();
    nd.dissect(&mut verts);
    debug_assert_eq!(nd.order.len(), n);
}

struct Dissection<'a> {
    x: &'a [f64],
    y: &'a [f64],
    start: &'a [u32],
    adj: &'a [u32],
    /// Which part of the current split each bubble is in (fresh labels per split).
    label: Vec<u32>,
    next_label: u32,
    order: &'a mut Vec<u32>,
    /// Scratch of the leaf orderings: local index of each bubble and the leaf's pattern.
    local: Vec<u32>,
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
    perm: Vec<u32>,
    perm_inv: Vec<u32>,
}

impl Dissection<'_> {
    /// Orders a small subset by minimum degree on the subgraph it induces.
    fn leaf_amd(&mut self, verts: &[u32]) {
        let m = verts.len();
        let lab = self.next_label;
        self.next_label += 1;
        for (k, &v) in verts.iter().enumerate() {
            self.label[v as usize] = lab;
            self.local[v as usize] = k as u32;
        }
        self.col_ptr.clear();
        self.col_ptr.push(0);
        self.row_idx.clear();
        for &v in verts {
            let v = v as usize;
            let col = self.row_idx.len();
            for &w in &self.adj[self.start[v] as usize..self.start[v + 1] as usize] {
                if self.label[w as usize] == lab {
                    self.row_idx.push(self.local[w as usize]);
                }
            }
            self.row_idx[col..].sort_unstable();
            self.col_ptr.push(self.row_idx.len() as u32);
        }
        self.perm.clear();
        self.perm.resize(m, 0);
        self.perm_inv.clear();
        self.perm_inv.resize(m, 0);
        let pattern =
            SymbolicSparseColMatRef::new_checked(m, m, &self.col_ptr, None, &self.row_idx);
        let mut mem = MemBuffer::new(amd::order_maybe_unsorted_scratch::<u32>(
            m,
            self.row_idx.len(),
        ));
        amd::order_maybe_unsorted(
            &mut self.perm,
            &mut self.perm_inv,
            pattern,
            amd::Control::default(),
            MemStack::new(&mut mem),
        )
        .expect("minimum degree of a valid pattern");
        for &k in &self.perm {
            self.order.push(verts[k as usize]);
        }
    }

    fn dissect(&mut self, verts: &mut [u32]) {
        if verts.len() <= LEAF {
            self.leaf_amd(verts);
            return;
        }
        let (x, y) = (self.x, self.y);
        let extent = |c: &[f64]| {
            let (lo, hi) = verts
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                    (l.min(c[v as usize]), h.max(c[v as usize]))
                });
            hi - lo
        };
        let coord = if extent(x) >= extent(y) { x } else { y };
        let key = |v: &u32| (coord[*v as usize], *v);
        let mid = verts.len() / 2;
        verts.select_nth_unstable_by(mid, |a, b| {
            key(a).partial_cmp(&key(b)).expect("finite positions")
        });
        let (la, lb) = (self.next_label, self.next_label + 1);
        self.next_label += 2;
        let (a, b) = verts.split_at_mut(mid);
        for &v in a.iter() {
            self.label[v as usize] = la;
        }
        for &v in b.iter() {
            self.label[v as usize] = lb;
        }
        let sep_label = self.min_cover_separator(a, b, la, lb);
        // Partition each half into interior then separator; both interiors are dissected.
        let split = |part: &mut [u32], label: &[u32]| {
            let mut w = 0;
            for r in 0..part.len() {
                if label[part[r] as usize] != sep_label {
                    part.swap(w, r);
                    w += 1;
                }
            }
            w
        };
        let wa = split(a, &self.label);
        let wb = split(b, &self.label);
        let mut sep: Vec<u32> = a[wa..].iter().chain(&b[wb..]).copied().collect();
        sep.sort_unstable();
        self.dissect(&mut a[..wa]);
        self.dissect(&mut b[..wb]);
        self.order.extend_from_slice(&sep);
    }

    /// Relabels a minimum vertex cover of the edges between halves `a` (label `la`) and `b`
    /// (label `lb`) with a fresh label, returned: by König's theorem from a maximum matching,
    /// it is the thinnest separator the cut line allows, usually mixing both sides.
    fn min_cover_separator(&mut self, a: &[u32], b: &[u32], la: u32, lb: u32) -> u32 {
        const NONE: u32 = u32::MAX;
        // Boundary bubbles of each side, with local indices and the cut edges from the left.
        let mut left: Vec<u32> = Vec::new();
        let mut right: Vec<u32> = Vec::new();
        let mut edge_start: Vec<u32> = vec![0];
        let mut edges: Vec<u32> = Vec::new();
        let lr = self.next_label;
        self.next_label += 1;
        for &w in b {
            let w = w as usize;
            if self.adj[self.start[w] as usize..self.start[w + 1] as usize]
                .iter()
                .any(|&v| self.label[v as usize] == la)
            {
                self.local[w] = right.len() as u32;
                right.push(w as u32);
            }
        }
        for &w in &right {
            self.label[w as usize] = lr;
        }
        for &v in a {
            let v = v as usize;
            let e0 = edges.len();
            for &w in &self.adj[self.start[v] as usize..self.start[v + 1] as usize] {
                if self.label[w as usize] == lr {
                    edges.push(self.local[w as usize]);
                }
            }
            if edges.len() > e0 {
                left.push(v as u32);
                edge_start.push(edges.len() as u32);
            }
        }
        // Maximum matching by augmenting paths (breadth first, deterministic).
        let (nl, nr) = (left.len(), right.len());
        let mut match_l = vec![NONE; nl];
        let mut match_r = vec![NONE; nr];
        let mut parent = vec![NONE; nr];
        let mut seen = vec![NONE; nr];
        let mut queue: Vec<u32> = Vec::new();
        for root in 0..nl {
            queue.clear();
            queue.push(root as u32);
            let mut head = 0;
            let mut free = NONE;
            'bfs: while head < queue.len() {
                let l = queue[head] as usize;
                head += 1;
                for &r in &edges[edge_start[l] as usize..edge_start[l + 1] as usize] {
                    if seen[r as usize] == root as u32 {
                        continue;
                    }
                    seen[r as usize] = root as u32;
                    parent[r as usize] = l as u32;
                    if match_r[r as usize] == NONE {
                        free = r;
                        break 'bfs;
                    }
                    queue.push(match_r[r as usize]);
                }
            }
            // Flip the alternating path back to the root.
            let mut r = free;
            while r != NONE {
                let l = parent[r as usize];
                let next = match_l[l as usize];
                match_l[l as usize] = r;
                match_r[r as usize] = l;
                r = next;
            }
        }
        // König: Z = reachable from unmatched left bubbles by alternating paths; the cover is
        // (left ∖ Z) ∪ (right ∩ Z).
        let mut in_z_l = vec![false; nl];
        let mut in_z_r = vec![false; nr];
        queue.clear();
        for l in 0..nl {
            if match_l[l] == NONE {
                in_z_l[l] = true;
                queue.push(l as u32);
            }
        }
        let mut head = 0;
        while head < queue.len() {
            let l = queue[head] as usize;
            head += 1;
            for &r in &edges[edge_start[l] as usize..edge_start[l + 1] as usize] {
                let r = r as usize;
                if !in_z_r[r] {
                    in_z_r[r] = true;
                    let m = match_r[r];
                    if m != NONE && !in_z_l[m as usize] {
                        in_z_l[m as usize] = true;
                        queue.push(m);
                    }
                }
            }
        }
        let sep = self.next_label;
        self.next_label += 1;
        for r in 0..nr {
            let w = right[r] as usize;
            self.label[w] = if in_z_r[r] { sep } else { lb };
        }
        for l in 0..nl {
            if !in_z_l[l] {
                self.label[left[l] as usize] = sep;
            }
        }
        sep
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orders_every_bubble_once() {
        // A 30×30 periodic grid graph.
        let k = 30usize;
        let n = k * k;
        let x: Vec<f64> = (0..n).map(|i| (i / k) as f64).collect();
        let y: Vec<f64> = (0..n).map(|i| (i % k) as f64).collect();
        let (mut pi, mut pj) = (Vec::new(), Vec::new());
        for i in 0..n {
            let (r, c) = (i / k, i % k);
            for j in [((r + 1) % k) * k + c, r * k + (c + 1) % k] {
                pi.push(i.min(j) as u32);
                pj.push(i.max(j) as u32);
            }
        }
        let mut order = Vec::new();
        nested_dissection(&x, &y, &pi, &pj, &mut order);
        let mut seen = vec![false; n];
        for &v in &order {
            assert!(!seen[v as usize]);
            seen[v as usize] = true;
        }
        assert_eq!(order.len(), n);
    }
}
