//! 2-D slices of a safe set: fix every coordinate but two and clip.
//!
//! The slice of `S = {z : A z <= b}` with `z_k = value_k` for all `k` but
//! the axes `(i, j)` is the convex polygon `{(x, y) : A_i x + A_j y <= b -
//! sum_k A_k value_k}`. It is computed exactly (up to double rounding) by
//! clipping the ODD rectangle of the two axes by each half-plane
//! (Sutherland–Hodgman on a convex polygon), not by sampling.

/// A slice: its axes, the fixed values and the polygon's vertices in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Slice {
    pub axes: (usize, usize),
    /// The full state with the axes' entries ignored.
    pub at: Vec<f64>,
    /// Counter-clockwise or clockwise, no repeated first vertex; empty if the slice is empty.
    pub vertices: Vec<(f64, f64)>,
}

/// Clip the convex polygon `poly` by `a x + b y <= c`.
fn clip(poly: &[(f64, f64)], a: f64, b: f64, c: f64) -> Vec<(f64, f64)> {
    let f = |p: (f64, f64)| a * p.0 + b * p.1 - c;
    let mut out = Vec::with_capacity(poly.len() + 1);
    for k in 0..poly.len() {
        let p = poly[k];
        let q = poly[(k + 1) % poly.len()];
        let (fp, fq) = (f(p), f(q));
        if fp <= 0.0 {
            out.push(p);
        }
        if (fp < 0.0 && fq > 0.0) || (fp > 0.0 && fq < 0.0) {
            let t = fp / (fp - fq);
            out.push((p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1)));
        }
    }
    out
}

/// The slice of `{z : a z <= b}` over `axes`, within the rectangle `lo..hi`
/// of the two axes, at the state `at` (its axis entries are ignored).
pub fn slice(
    a: &[Vec<f64>],
    b: &[f64],
    axes: (usize, usize),
    at: &[f64],
    lo: (f64, f64),
    hi: (f64, f64),
) -> Slice {
    let (i, j) = axes;
    let mut poly = vec![(lo.0, lo.1), (hi.0, lo.1), (hi.0, hi.1), (lo.0, hi.1)];
    for (row, r) in a.iter().zip(b) {
        let rest: f64 = row
            .iter()
            .zip(at)
            .enumerate()
            .filter(|(k, _)| *k != i && *k != j)
            .map(|(_, (c, x))| c * x)
            .sum();
        let c = r - rest;
        if row[i] == 0.0 && row[j] == 0.0 {
            if c < 0.0 {
                poly.clear();
            }
            continue;
        }
        poly = clip(&poly, row[i], row[j], c);
        if poly.is_empty() {
            break;
        }
    }
    // Drop vertices that coincide (clipping through a vertex repeats it).
    let mut vertices: Vec<(f64, f64)> = Vec::with_capacity(poly.len());
    for p in poly {
        let scale = 1e-12 * (1.0 + p.0.abs() + p.1.abs());
        if vertices
            .last()
            .is_none_or(|q| (q.0 - p.0).abs() > scale || (q.1 - p.1).abs() > scale)
        {
            vertices.push(p);
        }
    }
    if vertices.len() > 1 {
        let (f, l) = (vertices[0], vertices[vertices.len() - 1]);
        let scale = 1e-12 * (1.0 + f.0.abs() + f.1.abs());
        if (f.0 - l.0).abs() <= scale && (f.1 - l.1).abs() <= scale {
            vertices.pop();
        }
    }
    Slice {
        axes,
        at: at.to_vec(),
        vertices,
    }
}

impl Slice {
    /// The state of a point `(x, y)` of the slice.
    pub fn state(&self, x: f64, y: f64) -> Vec<f64> {
        let mut z = self.at.clone();
        z[self.axes.0] = x;
        z[self.axes.1] = y;
        z
    }

    pub fn area(&self) -> f64 {
        let v = &self.vertices;
        (0..v.len())
            .map(|k| {
                let (p, q) = (v[k], v[(k + 1) % v.len()]);
                p.0 * q.1 - q.0 * p.1
            })
            .sum::<f64>()
            .abs()
            / 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_from_a_cube_cut() {
        // x + y + z <= 1, x, y, z >= 0; slice z = 0.5 over (x, y): triangle of legs 0.5.
        let a = vec![
            vec![1.0, 1.0, 1.0],
            vec![-1.0, 0.0, 0.0],
            vec![0.0, -1.0, 0.0],
            vec![0.0, 0.0, -1.0],
        ];
        let b = vec![1.0, 0.0, 0.0, 0.0];
        let s = slice(&a, &b, (0, 1), &[0.0, 0.0, 0.5], (-5.0, -5.0), (5.0, 5.0));
        assert_eq!(s.vertices.len(), 3, "{:?}", s.vertices);
        assert!((s.area() - 0.125).abs() < 1e-12);
        // Fixed coordinate outside: empty.
        let e = slice(&a, &b, (0, 1), &[0.0, 0.0, -0.5], (-5.0, -5.0), (5.0, 5.0));
        assert!(e.vertices.is_empty());
    }
}
