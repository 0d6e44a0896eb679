//! The depth-first enumeration of activation regions and the check of each
//! affine piece against the lifted rows.

use super::*;

pub(super) fn explore(sh: &Shared, band: &Band, mut node: Node) {
    let last = sh.net.layers.len() - 1;
    loop {
        if sh.halted() {
            return;
        }
        if node.layer == last {
            leaf(sh, band, &node.poly, &node.pre[0], &node.witnesses);
            return;
        }
        if node.neuron == node.pre.len() {
            let post = std::mem::take(&mut node.post);
            node.layer += 1;
            node.neuron = 0;
            node.pre = layer_pre(sh.net, node.layer, &post);
            continue;
        }
        if sh.net.layers[node.layer].activation == Activation::Identity {
            // A hidden affine layer: no split, pass it on.
            node.post = std::mem::take(&mut node.pre);
            node.neuron = node.post.len();
            node.pre = node.post.clone();
            continue;
        }
        let y = node.pre[node.neuron].clone();
        let (ylo, yhi) = y.range(&band.lo, &band.hi);
        let delta = y.delta(&band.lo, &band.hi);
        let mut phase = if yhi <= 0.0 {
            Some(false)
        } else if ylo >= 0.0 {
            Some(true)
        } else {
            None
        };
        if phase.is_none() {
            let pos = node.witnesses.iter().any(|w| y.at(w) > delta);
            let neg = node.witnesses.iter().any(|w| y.at(w) < -delta);
            if !(pos && neg) {
                // Try to prove the sign that no witness contradicts.
                let tries: &[bool] = if pos {
                    &[true]
                } else if neg {
                    &[false]
                } else {
                    &[false, true]
                };
                for &active in tries {
                    let f = if active {
                        Aff {
                            c: y.c.iter().map(|x| -x).collect(),
                            d: -y.d,
                        }
                    } else {
                        y.clone()
                    };
                    match sh.maximize(&f, &node.poly, &band.lo, &band.hi) {
                        Max::Empty => return,
                        Max::Bound { ub, x, .. } => {
                            if ub <= 0.0 {
                                phase = Some(active);
                                break;
                            }
                            node.witnesses.push(x);
                        }
                        Max::Failed(m) => {
                            sh.give_up(format!("band {}: {m}", band.index));
                            return;
                        }
                    }
                }
            }
        }
        match phase {
            Some(active) => {
                node.post.push(if active { y } else { Aff::zero(sh.n) });
                node.neuron += 1;
            }
            None => {
                let neg_y = Aff {
                    c: y.c.iter().map(|x| -x).collect(),
                    d: -y.d,
                };
                // active: y >= -delta; inactive: y <= delta (overlap, never a gap)
                let a_poly = node.poly.with(&neg_y.c, y.d, delta);
                let i_poly = node.poly.with(&y.c, -y.d, delta);
                let (wa, wi): (Vec<_>, Vec<_>) =
                    node.witnesses.iter().cloned().partition(|w| y.at(w) >= 0.0);
                let mut a_post = node.post.clone();
                a_post.push(y);
                let mut i_post = std::mem::take(&mut node.post);
                i_post.push(Aff::zero(sh.n));
                let a = Node {
                    poly: a_poly,
                    layer: node.layer,
                    neuron: node.neuron + 1,
                    pre: node.pre.clone(),
                    post: a_post,
                    witnesses: wa,
                };
                let i = Node {
                    poly: i_poly,
                    layer: node.layer,
                    neuron: node.neuron + 1,
                    pre: std::mem::take(&mut node.pre),
                    post: i_post,
                    witnesses: wi,
                };
                rayon::join(|| explore(sh, band, a), || explore(sh, band, i));
                return;
            }
        }
    }
}

/// One activation region with output `out` (affine): check every saturation piece.
pub(super) fn leaf(sh: &Shared, band: &Band, poly: &Poly, out: &Aff, witnesses: &[Vec<f64>]) {
    let k = sh.regions.fetch_add(1, Ordering::Relaxed) + 1;
    if k > sh.opts.max_regions {
        sh.give_up(format!(
            "more than {} activation regions: raise max_regions",
            sh.opts.max_regions
        ));
        return;
    }
    let (a_min, a_max) = (sh.adm.a_min, sh.adm.a_max);
    let (mut nlo, mut nhi) = out.range(&band.lo, &band.hi);
    let delta = out.delta(&band.lo, &band.hi);
    // Tighten the output range with LPs when it decides which pieces exist.
    if nlo < a_min - delta || nhi > a_max + delta {
        if nhi > a_min - delta {
            let neg = Aff {
                c: out.c.iter().map(|x| -x).collect(),
                d: -out.d,
            };
            match sh.maximize(&neg, poly, &band.lo, &band.hi) {
                Max::Empty => return,
                Max::Bound { ub, .. } => nlo = nlo.max(-ub),
                Max::Failed(m) => return sh.give_up(format!("band {}: {m}", band.index)),
            }
        }
        if nlo < a_max + delta {
            match sh.maximize(out, poly, &band.lo, &band.hi) {
                Max::Empty => return,
                Max::Bound { ub, .. } => nhi = nhi.min(ub),
                Max::Failed(m) => return sh.give_up(format!("band {}: {m}", band.index)),
            }
        }
    }
    let _ = witnesses;
    // (command: None = the network's output, Some(a) = saturated; extra constraint)
    let mut pieces: Vec<(Option<f64>, Poly)> = Vec::new();
    if nlo <= a_min + delta {
        let p = if nhi <= a_min {
            poly.clone()
        } else {
            poly.with(&out.c, a_min - out.d, delta)
        };
        pieces.push((Some(a_min), p));
    }
    if nhi >= a_max - delta {
        let neg: Vec<f64> = out.c.iter().map(|x| -x).collect();
        let p = if nlo >= a_max {
            poly.clone()
        } else {
            poly.with(&neg, out.d - a_max, delta)
        };
        pieces.push((Some(a_max), p));
    }
    if nhi >= a_min - delta && nlo <= a_max + delta {
        let neg: Vec<f64> = out.c.iter().map(|x| -x).collect();
        let mut p = poly.clone();
        if nlo < a_min {
            p = p.with(&neg, out.d - a_min, delta);
        }
        if nhi > a_max {
            p = p.with(&out.c, a_max - out.d, delta);
        }
        pieces.push((None, p));
    }
    for (cmd, p) in pieces {
        sh.pieces.fetch_add(1, Ordering::Relaxed);
        let rows: Vec<usize> = match cmd {
            Some(a) if a == a_min => band.at_min.clone(),
            Some(_) => band.at_max.clone(),
            None => band.either.clone(),
        };
        let make = |k: usize| {
            let row = &band.rows[k];
            match cmd {
                Some(a) => Aff {
                    c: row.z.clone(),
                    d: row.cmd * a - row.rhs,
                },
                None => Aff {
                    c: row
                        .z
                        .iter()
                        .zip(&out.c)
                        .map(|(z, g)| z + row.cmd * g)
                        .collect(),
                    d: row.cmd * out.d - row.rhs,
                },
            }
        };
        // Rows the band's box cannot clear; with many, a certified box of the
        // piece (2n LPs) usually clears most of them.
        let mut cand: Vec<(usize, Aff)> = rows
            .into_iter()
            .map(|k| (k, make(k)))
            .filter(|(_, f)| f.range(&band.lo, &band.hi).1 > sh.opts.tol)
            .collect();
        let (mut lo, mut hi) = (band.lo.clone(), band.hi.clone());
        if cand.len() > 2 * sh.n {
            let mut empty = false;
            for j in 0..sh.n {
                for sign in [1.0, -1.0] {
                    let mut e = Aff::zero(sh.n);
                    e.c[j] = sign;
                    match sh.maximize(&e, &p, &band.lo, &band.hi) {
                        Max::Empty => empty = true,
                        Max::Bound { ub, .. } if sign > 0.0 => hi[j] = hi[j].min(ub),
                        Max::Bound { ub, .. } => lo[j] = lo[j].max(-ub),
                        Max::Failed(_) => {}
                    }
                    if empty {
                        break;
                    }
                }
                if empty {
                    break;
                }
            }
            if empty {
                continue;
            }
            // A piece thinner than rounding: keep the band's box (still valid).
            if (0..sh.n).any(|j| lo[j] > hi[j]) {
                lo = band.lo.clone();
                hi = band.hi.clone();
            }
            cand.retain(|(_, f)| f.range(&lo, &hi).1 > sh.opts.tol);
        }
        for (k, f) in cand {
            if sh.halted() {
                return;
            }
            let row = &band.rows[k];
            match sh.maximize(&f, &p, &lo, &hi) {
                Max::Empty => break,
                Max::Bound { ub, .. } if ub <= sh.opts.tol => {}
                Max::Bound { value, x, ub } => {
                    if value > sh.opts.tol {
                        if confirm(sh, band.index, &band.poly, &x, &band.interior) {
                            // Exhaustive (benchmark) mode: go on as if this row had held.
                            if sh.opts.exhaustive {
                                continue;
                            }
                            return;
                        }
                        if sh.stop.load(Ordering::Relaxed) {
                            return;
                        }
                        // The maximiser lies in a relaxation sliver, where the
                        // piece's formula is not the network: decide on the exact piece.
                        match sh.maximize(&f, &p.exact(), &lo, &hi) {
                            Max::Empty => break,
                            Max::Bound { ub, .. } if ub <= sh.opts.tol => continue,
                            Max::Bound { value, x, ub } => {
                                if value > sh.opts.tol
                                    && confirm(sh, band.index, &band.poly, &x, &band.interior)
                                {
                                    if sh.opts.exhaustive {
                                        continue;
                                    }
                                    return;
                                }
                                if !sh.stop.load(Ordering::Relaxed) {
                                    sh.give_up(format!(
                                        "band {}: row {} is exceeded by {value:.3e} (bound {ub:.3e}) on an affine piece but the maximiser does not replay with the network",
                                        band.index, row.row
                                    ));
                                }
                                return;
                            }
                            Max::Failed(m) => {
                                return sh
                                    .give_up(format!("band {}: row {}: {m}", band.index, row.row))
                            }
                        }
                    }
                    return sh.give_up(format!(
                        "band {}: row {}: LP optimum {value:.3e} <= tol but the rigorous bound {ub:.3e} is not",
                        band.index, row.row
                    ));
                }
                Max::Failed(m) => {
                    return sh.give_up(format!("band {}: row {}: {m}", band.index, row.row))
                }
            }
        }
    }
}

/// Turn an LP maximiser into a counterexample: move it into `S` ∩ band if
/// needed (towards an interior point), evaluate the network in f64, look for
/// the worst violated row, then replay natively. Records it on success.
pub(super) fn confirm(sh: &Shared, band: usize, bpoly: &Poly, x: &[f64], interior: &[f64]) -> bool {
    let tol = sh.opts.tol;
    for t in [0.0, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4] {
        let z: Vec<f64> = x
            .iter()
            .zip(interior)
            .map(|(a, c)| a + t * (c - a))
            .collect();
        if bpoly.max_violation(&z) > 0.0 {
            continue;
        }
        let cmd = sh.net.eval(&sh.map.apply(&z, sh.params));
        let sat = sh.model.sat(cmd);
        let Some(v) = sh.adm.violation(sh.model, &z, sat, tol) else {
            continue;
        };
        let replayed = match &sh.opts.replay {
            Some(replay) => match replay(&z) {
                Ok(native) => sh
                    .adm
                    .violation(sh.model, &z, sh.model.sat(native), tol)
                    .is_some(),
                Err(_) => false,
            },
            // Without deployment code the f64 evaluation of the network is the replay.
            None => true,
        };
        if !replayed {
            sh.give_up(format!("counterexample at {} found with the network but the native deployment code does not reproduce it (tool defect or deployment mismatch)", portcheck_results::render::state(&z)));
            return false;
        }
        let mut g = sh.found.lock().unwrap();
        if g.is_none() {
            *g = Some((
                Counterexample {
                    state: z,
                    a_t: v.a_t,
                    w: v.w,
                    command: cmd,
                    violated: v.violated(),
                    replayed: sh.opts.replay.is_some(),
                },
                band,
            ));
        }
        drop(g);
        sh.cex_found.store(true, Ordering::Relaxed);
        if !sh.opts.exhaustive {
            sh.stop.store(true, Ordering::Relaxed);
        }
        return true;
    }
    false
}
