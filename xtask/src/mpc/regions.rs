//! Region geometry of the explicit law: merging regions with one affine
//! law, pruning redundant rows, Chebyshev centres, and the sampling RNG.

use super::*;

/// Laws closer than this (scaled coordinates) are the same law.
pub(super) const LAW_TOL: f64 = 1e-10;
/// LP tolerance of the merge tests (scaled coordinates).
pub(super) const MERGE_TOL: f64 = 1e-9;

pub(super) fn max_over(c: &[f64], rows: &[Vec<f64>], rhs: &[f64]) -> Option<f64> {
    match lp::maximize(c, rows, rhs) {
        Solution::Optimal { value, .. } => Some(value),
        Solution::Infeasible => Some(f64::NEG_INFINITY),
        _ => None,
    }
}

/// `P u Q` as one polytope when the union is convex (Bemporad, Fukuda and
/// Torrisi 2001: the union is convex iff it equals its envelope, the rows of
/// each set that hold on the other), within the domain.
pub(super) fn convex_union(
    p: &Region,
    q: &Region,
    domain: &(Vec<Vec<f64>>, Vec<f64>),
) -> Option<(Vec<Vec<f64>>, Vec<f64>)> {
    let holds_on = |row: &[f64], b: f64, other: &Region| {
        max_over(row, &other.rows, &other.rhs).is_some_and(|m| m <= b + MERGE_TOL)
    };
    let (mut env_rows, mut env_rhs) = (domain.0.clone(), domain.1.clone());
    let (mut out_p, mut out_q) = (Vec::new(), Vec::new());
    for (a, b) in [(p, q), (q, p)] {
        for (row, r) in a.rows.iter().zip(&a.rhs) {
            if holds_on(row, *r, b) {
                env_rows.push(row.clone());
                env_rhs.push(*r);
            } else if std::ptr::eq(a, p) {
                out_p.push((row.clone(), *r));
            } else {
                out_q.push((row.clone(), *r));
            }
        }
    }
    // Every point of the envelope outside P (it violates a row of P that Q
    // does not satisfy) must lie in Q.
    for (row, r) in &out_p {
        let mut pr = env_rows.clone();
        let mut pb = env_rhs.clone();
        pr.push(row.iter().map(|x| -x).collect());
        pb.push(-r);
        for (qrow, qr) in &out_q {
            if max_over(qrow, &pr, &pb)? > qr + MERGE_TOL {
                return None;
            }
        }
    }
    prune(env_rows, env_rhs)
}

/// Greedy merging of neighbouring regions with the same law whose union is
/// convex (the explicit law is unchanged; fewer regions to locate).
pub(super) fn merge(regions: Vec<Region>, domain: &(Vec<Vec<f64>>, Vec<f64>)) -> Vec<Region> {
    let same_law = |a: &Region, b: &Region| {
        (a.offset - b.offset).abs() <= LAW_TOL
            && a.gain
                .iter()
                .zip(&b.gain)
                .all(|(x, y)| (x - y).abs() <= LAW_TOL)
    };
    // Neighbours share a facet plane with opposite normals.
    let adjacent = |a: &Region, b: &Region| {
        a.rows.iter().zip(&a.rhs).any(|(ra, ba)| {
            b.rows.iter().zip(&b.rhs).any(|(rb, bb)| {
                (ba + bb).abs() <= 1e-7 && ra.iter().zip(rb).all(|(x, y)| (x + y).abs() <= 1e-7)
            })
        })
    };
    let mut out: Vec<Region> = regions;
    loop {
        let mut merged_any = false;
        let mut i = 0;
        while i < out.len() {
            let mut j = i + 1;
            while j < out.len() {
                if same_law(&out[i], &out[j]) && adjacent(&out[i], &out[j]) {
                    if let Some((rows, rhs)) = convex_union(&out[i], &out[j], domain) {
                        out[i].rows = rows;
                        out[i].rhs = rhs;
                        out.remove(j);
                        merged_any = true;
                        continue;
                    }
                }
                j += 1;
            }
            i += 1;
        }
        if !merged_any {
            return out;
        }
    }
}

/// Remove duplicate and redundant rows; `None` when the region is not full-dimensional.
pub(super) fn prune(rows: Vec<Vec<f64>>, rhs: Vec<f64>) -> Option<(Vec<Vec<f64>>, Vec<f64>)> {
    let (_, radius) = chebyshev(&rows, &rhs, None)?;
    if radius < MIN_RADIUS {
        return None;
    }
    let mut keep: Vec<bool> = vec![true; rows.len()];
    // Near-duplicates: keep the tighter one.
    for i in 0..rows.len() {
        for j in 0..i {
            if keep[j]
                && keep[i]
                && rows[i]
                    .iter()
                    .zip(&rows[j])
                    .all(|(a, b)| (a - b).abs() < 1e-12)
            {
                if rhs[i] < rhs[j] {
                    keep[j] = false;
                } else {
                    keep[i] = false;
                }
            }
        }
    }
    for j in 0..rows.len() {
        if !keep[j] {
            continue;
        }
        let mut r: Vec<Vec<f64>> = Vec::new();
        let mut b: Vec<f64> = Vec::new();
        for i in 0..rows.len() {
            if keep[i] {
                r.push(rows[i].clone());
                b.push(if i == j { rhs[i] + 1.0 } else { rhs[i] });
            }
        }
        if let Solution::Optimal { value, .. } = lp::maximize(&rows[j], &r, &b) {
            if value <= rhs[j] + 1e-9 {
                keep[j] = false;
            }
        }
    }
    let rows_k: Vec<Vec<f64>> = rows
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(r, _)| r.clone())
        .collect();
    let rhs_k: Vec<f64> = rhs
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(r, _)| *r)
        .collect();
    Some((rows_k, rhs_k))
}

/// Chebyshev centre and radius of `{rows th <= rhs}` (rows of unit norm);
/// with `on = Some(j)`, of the facet `row_j th = rhs_j` within it.
pub(super) fn chebyshev(
    rows: &[Vec<f64>],
    rhs: &[f64],
    on: Option<usize>,
) -> Option<(Vec<f64>, f64)> {
    let np = rows[0].len();
    let mut g = Vec::new();
    let mut h = Vec::new();
    let (mut e, mut f) = (Vec::new(), Vec::new());
    for (i, (r, b)) in rows.iter().zip(rhs).enumerate() {
        let mut row = r.clone();
        if Some(i) == on {
            row.push(0.0);
            e.push(row);
            f.push(*b);
            continue;
        }
        let nrm = match on {
            // Norm of the row projected onto the facet's plane.
            Some(j) => {
                let c = dot(r, &rows[j]);
                norm(
                    &r.iter()
                        .zip(&rows[j])
                        .map(|(x, y)| x - c * y)
                        .collect::<Vec<_>>(),
                )
            }
            None => 1.0,
        };
        row.push(nrm);
        g.push(row);
        h.push(*b);
    }
    let mut cap = vec![0.0; np + 1];
    cap[np] = 1.0;
    g.push(cap);
    h.push(1.0);
    let mut q = vec![0.0; np + 1];
    q[np] = -1.0;
    match lp::solve(&Problem {
        n: np + 1,
        q,
        g: &g,
        h: &h,
        e: &e,
        f: &f,
        ..Default::default()
    }) {
        Solution::Optimal { x, .. } => {
            let r = x[np];
            Some((x[..np].to_vec(), r))
        }
        _ => None,
    }
}

/// Deterministic generator (splitmix64) for the coverage samples.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}
