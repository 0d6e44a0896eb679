//! Proving cells: the initial cover of the safe set, splitting, the LP
//! requirement per cell and the CBMC run on it.

use super::*;
use crate::check::cells::Maximisers;

impl<'a> CellProof<'a> {
    /// The ODD box tightened to `S`, cut at the band borders ([`Geometry::initial_boxes`]).
    pub(super) fn initial_cells(&self) -> Vec<CellBox> {
        self.geo
            .initial_boxes()
            .into_iter()
            .map(|(band, lo, hi)| CellBox {
                id: format!("b{band}"),
                band,
                lo,
                hi,
                timeouts: 0,
            })
            .collect()
    }

    pub(super) fn requirement(&self, c: &CellBox) -> Option<Requirement> {
        self.geo
            .requirement(c.band, &c.lo, &c.hi, Maximisers::Interior)
    }

    pub(super) fn row_margin(
        &self,
        row: &crate::geometry::admissible::LiftedRow,
        zmax: &[f64],
    ) -> f64 {
        self.geo.row_margin(row, zmax)
    }

    pub(super) fn can_split(&self, c: &CellBox) -> Option<usize> {
        let (j, w) = self
            .split_dims
            .iter()
            .map(|&j| (j, (c.hi[j] - c.lo[j]) / self.scale[j]))
            .max_by(|a, b| a.1.total_cmp(&b.1))?;
        (w > MIN_WIDTH).then_some(j)
    }

    pub(super) fn split_timed_out(&self, mut c: CellBox, why: &str) -> CellVerdict {
        c.timeouts += 1;
        self.split(c, why)
    }

    pub(super) fn split(&self, c: CellBox, why: &str) -> CellVerdict {
        let Some(j) = self.can_split(&c) else {
            return CellVerdict::Undecided(format!(
                "cell {} (band {}, box {}) reached the minimum size undecided: {why}",
                c.id,
                c.band,
                portcheck_results::render::state_box(&c.lo, &c.hi)
            ));
        };
        if self.stats.cells.load(Ordering::Relaxed) >= MAX_CELLS {
            return CellVerdict::Undecided(format!(
                "more than {MAX_CELLS} cells needed; last: {why}"
            ));
        }
        self.stats.cells_split.fetch_add(1, Ordering::Relaxed);
        let mid = c.lo[j] + (c.hi[j] - c.lo[j]) / 2.0;
        let mut a = c.clone();
        let mut b = c;
        a.id = format!("{}_{j}l", a.id);
        a.hi[j] = mid;
        b.id = format!("{}_{j}h", b.id);
        b.lo[j] = mid;
        let (x, y) = rayon::join(|| self.prove(a), || self.prove(b));
        x.join(y)
    }

    /// Prove one cell (recursively splitting).
    pub(super) fn prove(&self, c: CellBox) -> CellVerdict {
        if self.stop.load(Ordering::Relaxed) {
            return CellVerdict::Stopped;
        }
        let n_cells = self.stats.cells.fetch_add(1, Ordering::Relaxed) + 1;
        if n_cells % 25 == 0 {
            (self.progress)(&format!(
                "proof: {n_cells} cells, {} CBMC runs",
                self.stats.cbmc_runs.load(Ordering::Relaxed)
            ));
        }
        let out = self.prove_cell(c);
        if !matches!(out, CellVerdict::Proved | CellVerdict::Stopped) {
            self.stop.store(true, Ordering::Relaxed);
        }
        out
    }

    pub(super) fn in_set(&self, z: &[f64]) -> bool {
        self.geo.in_set(z)
    }

    /// States of the cell for the native pre-screen: the LP maximisers and
    /// random points of the box that lie in `S`.
    pub(super) fn cell_points(&self, c: &CellBox, mut points: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        c.id.hash(&mut h);
        let mut rng = crate::check::falsify::Rng::new(h.finish());
        let mut found = 0;
        for _ in 0..PRESCREEN_TRIES {
            let z: Vec<f64> =
                c.lo.iter()
                    .zip(&c.hi)
                    .map(|(l, h)| l + (h - l) * rng.unit())
                    .collect();
            if self.in_set(&z) {
                points.push(z);
                found += 1;
                if found == PRESCREEN_POINTS {
                    break;
                }
            }
        }
        points
    }

    pub(super) fn prove_cell(&self, mut c: CellBox) -> CellVerdict {
        (c.lo, c.hi) = self.geo.tighten(&c.lo, &c.hi);
        let Some(Requirement {
            lo: lo_req,
            hi: hi_req,
            target,
            binding,
            points,
            ..
        }) = self.requirement(&c)
        else {
            self.stats.cells_empty.fetch_add(1, Ordering::Relaxed);
            return CellVerdict::Proved;
        };
        // Native pre-screen: a real violation is a counterexample; a command
        // outside [lo_req, hi_req] means range mode would be refuted anyway.
        let pts = self.cell_points(&c, points);
        let mut range_ok = lo_req <= hi_req;
        let mut sampled: Vec<(Vec<f64>, f64)> = Vec::new();
        if !pts.is_empty() {
            let batch = match self.replay.run(&pts, self.opts.timeout) {
                Ok(b) => b,
                Err(e) => return CellVerdict::Undecided(format!("native replay failed: {e}")),
            };
            for (z, &cmd) in pts.iter().zip(&batch.commands) {
                let in_s = self.in_set(z);
                if in_s {
                    if let j @ Judgement::Violated { .. } =
                        judge(self.model(), &self.geo.target, z, cmd, self.opts.tol)
                    {
                        return self.confirm_violation(z, cmd, j);
                    }
                }
                let u = self.model().sat(cmd);
                if !(u >= lo_req && u <= hi_req) {
                    range_ok = false;
                }
                if u.is_finite() {
                    sampled.push((z.clone(), u));
                }
            }
            match batch.stop {
                Stop::Done => {}
                Stop::Crashed { at, message } if self.in_set(&pts[at]) => {
                    return self.confirm_runtime(&pts[at], Some(&message))
                }
                Stop::Hung { at } if self.in_set(&pts[at]) => {
                    return self.confirm_runtime(&pts[at], None)
                }
                _ => range_ok = false,
            }
        }
        let Some(target) = target else {
            return self.split(c, NO_PIECE);
        };
        let mut why =
            format!("no single command range fits the cell (lo_req {lo_req:e}, hi_req {hi_req:e})");
        // Affine mode: the controller minus a fitted l.z, within a range the LPs allow.
        if !range_ok && !binding.is_empty() {
            if let Some(fitted) = self.affine_fit(&sampled) {
                // Products by powers of two are exact and cheap for CBMC: try
                // that l first, the fitted one if it does not fit.
                let cheap = powers_of_two(&fitted);
                let mut candidates = vec![cheap];
                if candidates[0] != fitted {
                    candidates.push(fitted);
                }
                let mut found = None;
                for l in candidates {
                    let (lo_d, hi_d) =
                        self.geo
                            .affine_range(target, c.band, &c.lo, &c.hi, &l, &binding, &[]);
                    let fits = lo_d <= hi_d
                        && sampled.iter().all(|(z, u)| {
                            let d = u - dot(&l, z);
                            d >= lo_d && d <= hi_d
                        });
                    found = Some((l, lo_d, hi_d, fits));
                    if fits {
                        break;
                    }
                }
                let (l, lo_d, hi_d, fits) = found.expect("one candidate");
                if fits {
                    self.stats.cells_affine.fetch_add(1, Ordering::Relaxed);
                    match self.run_mode(&c, Some((lo_d, hi_d)), Some(&l), (target, &[])) {
                        CellRun::Proved => return CellVerdict::Proved,
                        CellRun::Decided(o) => return o,
                        CellRun::Admissible(w) => why = w,
                        CellRun::TimedOut(w) => return self.split_timed_out(c, &w),
                    }
                } else {
                    why = format!("no affine enclosure of the command fits the cell (d in [{lo_d:e}, {hi_d:e}])");
                }
            }
        }
        if range_ok {
            self.stats.cells_range.fetch_add(1, Ordering::Relaxed);
            match self.run_mode(&c, Some((lo_req, hi_req)), None, (target, &[])) {
                CellRun::Proved => return CellVerdict::Proved,
                CellRun::Decided(o) => return o,
                CellRun::Admissible(w) => why = w,
                CellRun::TimedOut(w) => return self.split_timed_out(c, &w),
            }
        }
        if !binding.is_empty() && binding.len() <= MAX_LIFTED && self.can_split(&c).is_none() {
            self.stats.cells_rows.fetch_add(1, Ordering::Relaxed);
            match self.run_mode(&c, None, None, (target, &binding)) {
                CellRun::Proved => return CellVerdict::Proved,
                CellRun::Decided(o) => return o,
                CellRun::Admissible(w) => why = w,
                CellRun::TimedOut(w) => return self.split_timed_out(c, &w),
            }
        }
        self.split(c, &why)
    }

    /// Least-squares `l` with `sat(a) ~ c0 + l.z` over the samples (in scaled
    /// coordinates); `None` with too few samples. Any `l` is sound: it only
    /// decides how tight the enclosure can be.
    pub(super) fn affine_fit(&self, sampled: &[(Vec<f64>, f64)]) -> Option<Vec<f64>> {
        let n = self.model().n;
        let dims = &self.split_dims; // coordinates the controller may depend on
        let m = dims.len() + 1;
        if sampled.len() < m + 1 {
            return None;
        }
        let x = nalgebra::DMatrix::from_fn(sampled.len(), m, |i, j| {
            if j == 0 {
                1.0
            } else {
                sampled[i].0[dims[j - 1]] / self.scale[dims[j - 1]]
            }
        });
        let y = nalgebra::DVector::from_iterator(sampled.len(), sampled.iter().map(|(_, u)| *u));
        let coef = x.svd(true, true).solve(&y, 1e-12).ok()?;
        let mut l = vec![0.0; n];
        for (j, &d) in dims.iter().enumerate() {
            l[d] = coef[j + 1] / self.scale[d];
        }
        l.iter().all(|v| v.is_finite()).then_some(l)
    }

    /// Range or affine mode on the box alone first (no rows of `S` assumed:
    /// CBMC proves the question on a superset of the cell, and the row
    /// assumptions cost it several times the controller's own arithmetic)
    /// when the command at the box's corners and random points already
    /// answers it; with the rows that cut the box if that fails or CBMC
    /// refutes it outside `S`.
    pub(super) fn run_mode(
        &self,
        c: &CellBox,
        range: Option<(f64, f64)>,
        affine: Option<&[f64]>,
        lifted: (usize, &[usize]),
    ) -> CellRun {
        if let Some(range) = range.filter(|r| self.box_answers(c, *r, affine)) {
            match self.run_cell(c, Some(range), affine, lifted, false) {
                CellRun::Admissible(_) => {}
                other => return other,
            }
        }
        self.run_cell(c, range, affine, lifted, true)
    }

    /// The native command at the corners and random points of the whole box
    /// (in `S` or not) satisfies `lo <= sat(a) - l.z <= hi`.
    pub(super) fn box_answers(
        &self,
        c: &CellBox,
        (lo, hi): (f64, f64),
        affine: Option<&[f64]>,
    ) -> bool {
        let n = c.lo.len();
        if n > 12 {
            return false;
        }
        let mut pts: Vec<Vec<f64>> = (0..1usize << n)
            .map(|m| {
                (0..n)
                    .map(|j| if m >> j & 1 == 1 { c.hi[j] } else { c.lo[j] })
                    .collect()
            })
            .collect();
        let mut rng = crate::check::falsify::Rng::new(pts.len() as u64 ^ 0xb0c5);
        for _ in 0..PRESCREEN_POINTS {
            pts.push(
                c.lo.iter()
                    .zip(&c.hi)
                    .map(|(l, h)| l + (h - l) * rng.unit())
                    .collect(),
            );
        }
        let Ok(batch) = self.replay.run(&pts, self.opts.timeout) else {
            return false;
        };
        matches!(batch.stop, Stop::Done)
            && pts.iter().zip(&batch.commands).all(|(z, &a)| {
                let d = self.model().sat(a) - affine.map_or(0.0, |l| dot(l, z));
                // A margin for the rounding the harness's bounds account for.
                let m = 1e-9 * (1.0 + lo.abs().max(hi.abs()));
                d >= lo + m && d <= hi - m
            })
    }

    /// One CBMC run on a cell harness: range mode (`range`) or row mode
    /// (`lifted`: a piece of the target and its band rows); `with_rows`:
    /// assume the rows of `S` that cut the box.
    pub(super) fn run_cell(
        &self,
        c: &CellBox,
        range: Option<(f64, f64)>,
        affine: Option<&[f64]>,
        (target, lifted): (usize, &[usize]),
        with_rows: bool,
    ) -> CellRun {
        let set = &self.job.set;
        let rows: Vec<Row> = set
            .a
            .iter()
            .zip(&set.b)
            .enumerate()
            .filter(|(_, (r, b))| with_rows && box_max(r, &c.lo, &c.hi) > **b)
            .map(|(i, (r, b))| Row {
                index: i,
                coef: r,
                rhs: *b,
            })
            .collect();
        let zmax: Vec<f64> =
            c.lo.iter()
                .zip(&c.hi)
                .map(|(l, h)| l.abs().max(h.abs()))
                .collect();
        let band_rows = self.geo.target.rows(target, c.band);
        let lifted: Vec<harness::Lifted> = lifted
            .iter()
            .map(|&k| {
                let r = &band_rows[k];
                harness::Lifted {
                    index: r.row,
                    z: &r.z,
                    cmd: r.cmd,
                    rhs: r.rhs,
                    extra_margin: self.row_margin(r, &zmax),
                }
            })
            .collect();
        let names = self.model().vhc.state_names();
        let mode = match (range, affine) {
            (Some(_), Some(_)) => "affine",
            (Some(_), None) => "range",
            _ => "rows",
        };
        let text = harness::cell(
            &self.meta,
            &harness::Cell {
                id: c.id.clone(),
                band: c.band,
                names: &names,
                lo: &c.lo,
                hi: &c.hi,
                rows,
                a_min: self.geo.target.a_min,
                a_max: self.geo.target.a_max,
                range,
                affine,
                lifted,
                finite: harness::Finite::Asserted,
            },
        );
        let rows_tag = if with_rows { "" } else { "-box" };
        let path = self
            .dir
            .join("cells")
            .join(format!("{}-{mode}{rows_tag}.c", c.id));
        if let Err(e) = std::fs::write(&path, text) {
            return CellRun::Decided(CellVerdict::Undecided(format!("{}: {e}", path.display())));
        }
        self.stats.cells_cbmc.fetch_add(1, Ordering::Relaxed);
        let out = self.cbmc(&path);
        if out.proved() {
            if std::env::var_os("PORTCHECK_KEEP").is_none() {
                let _ = std::fs::remove_file(&path);
            }
            return CellRun::Proved;
        }
        if out.status == cbmc::RunStatus::Cancelled {
            return CellRun::Decided(CellVerdict::Stopped);
        }
        if out.status == cbmc::RunStatus::Timeout && c.timeouts < MAX_TIMEOUT_SPLITS {
            return CellRun::TimedOut(format!(
                "CBMC timed out after {:.1} s on cell {}",
                out.seconds, c.id
            ));
        }
        let fails = out.failures();
        if fails.is_empty() {
            return CellRun::Decided(CellVerdict::Undecided(format!(
                "cell {} ({}): {}",
                c.id,
                path.display(),
                out.problem()
                    .unwrap_or_else(|| "CBMC neither proved nor refuted".into())
            )));
        }
        self.refuted(c, &fails, &path)
    }
}

/// `l` with every coefficient rounded to the nearest power of two (in
/// log scale; zero stays zero): the harness's `l.z` then has no rounding in
/// its products. Any `l` is sound (see `affine_fit`).
fn powers_of_two(l: &[f64]) -> Vec<f64> {
    l.iter()
        .map(|&x| {
            if x == 0.0 || !x.is_finite() {
                0.0
            } else {
                x.signum() * 2f64.powi(x.abs().log2().round() as i32)
            }
        })
        .collect()
}
