//! A uniform bucket grid over the maze world [0, 1]^2: RRT*'s spatial index for nearest-first and radius queries.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

const NONE: u32 = u32::MAX;

/// Points in square cells of side `cell`, each cell a linked list of point
/// indices (no allocation per cell). Points outside [0, 1]^2 go to the
/// nearest border cell, so every query stays correct, only slower.
#[derive(Debug, Clone)]
pub struct Grid {
    side: usize,
    cell: f32,
    head: Vec<u32>,
    next: Vec<u32>,
    points: Vec<[f32; 2]>,
    /// Scratch heap of (squared distance bits, index) for [`Grid::nearest_where`].
    heap: BinaryHeap<Reverse<(u32, u32)>>,
}

impl Grid {
    /// An empty grid with cells of side `cell` (0 < cell <= 1).
    pub fn new(cell: f32) -> Self {
        assert!(cell > 0.0 && cell <= 1.0, "cell side must be in (0, 1]");
        let side = (1.0 / cell).ceil() as usize;
        Grid {
            side,
            cell,
            head: vec![NONE; side * side],
            next: Vec::new(),
            points: Vec::new(),
            heap: BinaryHeap::new(),
        }
    }

    /// Point `i`.
    pub fn point(&self, i: u32) -> [f32; 2] {
        self.points[i as usize]
    }

    fn coord(&self, v: f32) -> usize {
        ((v / self.cell).floor().max(0.0) as usize).min(self.side - 1)
    }

    /// Adds a point and returns its index (0, 1, 2, ... in insertion order).
    pub fn insert(&mut self, p: [f32; 2]) -> u32 {
        let i = self.points.len() as u32;
        let c = self.coord(p[1]) * self.side + self.coord(p[0]);
        self.points.push(p);
        self.next.push(self.head[c]);
        self.head[c] = i;
        i
    }

    fn visit_cell(&self, cx: usize, cy: usize, mut f: impl FnMut(u32)) {
        let mut i = self.head[cy * self.side + cx];
        while i != NONE {
            f(i);
            i = self.next[i as usize];
        }
    }

    /// Calls `f(index, distance)` for every point within `r` of `p` (in no particular order).
    pub fn within(&self, p: [f32; 2], r: f32, mut f: impl FnMut(u32, f32)) {
        let (x0, x1) = (self.coord(p[0] - r), self.coord(p[0] + r));
        let (y0, y1) = (self.coord(p[1] - r), self.coord(p[1] + r));
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                self.visit_cell(cx, cy, |i| {
                    let d = dist(p, self.points[i as usize]);
                    if d <= r {
                        f(i, d);
                    }
                });
            }
        }
    }

    /// The point nearest to `p` among those for which `pred` holds, trying
    /// points in order of increasing distance (ties: lower index first).
    pub fn nearest_where(
        &mut self,
        p: [f32; 2],
        mut pred: impl FnMut([f32; 2]) -> bool,
    ) -> Option<u32> {
        let mut heap = std::mem::take(&mut self.heap);
        heap.clear();
        let (cx, cy) = (self.coord(p[0]) as isize, self.coord(p[1]) as isize);
        let last = self.side as isize - 1;
        let max_r = cx.max(last - cx).max(cy).max(last - cy);
        let mut found = None;
        'rings: for r in 0..=max_r {
            for dy in -r..=r {
                let y = cy + dy;
                if !(0..=last).contains(&y) {
                    continue;
                }
                let step = if dy.abs() == r { 1 } else { (2 * r).max(1) };
                let mut dx = -r;
                while dx <= r {
                    let x = cx + dx;
                    if (0..=last).contains(&x) {
                        self.visit_cell(x as usize, y as usize, |i| {
                            let d2 = dist2(p, self.points[i as usize]);
                            heap.push(Reverse((d2.to_bits(), i)));
                        });
                    }
                    dx += step;
                }
            }
            // Points not pushed yet lie in rings > r, at least r cells away.
            let bound = if r == max_r {
                f32::INFINITY
            } else {
                let b = r as f32 * self.cell;
                b * b
            };
            while let Some(&Reverse((d2, i))) = heap.peek() {
                if f32::from_bits(d2) > bound {
                    break;
                }
                heap.pop();
                if pred(self.points[i as usize]) {
                    found = Some(i);
                    break 'rings;
                }
            }
        }
        self.heap = heap;
        found
    }
}

/// Squared Euclidean distance.
pub fn dist2(a: [f32; 2], b: [f32; 2]) -> f32 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    dx * dx + dy * dy
}

/// Euclidean distance.
pub fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    dist2(a, b).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn queries_agree_with_linear_scans() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut g = Grid::new(0.1);
        let pts: Vec<[f32; 2]> = (0..400).map(|_| [rng.random(), rng.random()]).collect();
        for &p in &pts {
            g.insert(p);
        }
        for _ in 0..300 {
            let q = [rng.random_range(-0.2..1.2), rng.random_range(-0.2..1.2)];
            // Nearest with a predicate that rejects about half the points.
            let ok = |p: [f32; 2]| p[0] + p[1] > 0.8;
            let want = (0..pts.len() as u32)
                .filter(|&i| ok(pts[i as usize]))
                .min_by(|&a, &b| {
                    dist2(q, pts[a as usize])
                        .total_cmp(&dist2(q, pts[b as usize]))
                        .then(a.cmp(&b))
                });
            assert_eq!(g.nearest_where(q, ok), want);
            assert_eq!(g.nearest_where(q, |_| false), None);
            // Radius query.
            let r = rng.random_range(0.0..0.3);
            let mut got = Vec::new();
            g.within(q, r, |i, d| {
                assert!((d - dist(q, pts[i as usize])).abs() < 1e-7);
                got.push(i);
            });
            got.sort_unstable();
            let want: Vec<u32> = (0..pts.len() as u32)
                .filter(|&i| dist(q, pts[i as usize]) <= r)
                .collect();
            assert_eq!(got, want);
        }
    }
}
