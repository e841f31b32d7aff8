//! Root locus: the closed-loop poles of den(s) + k·num(s) over a range of gains k, and the
//! breakaway points where real branches meet and leave the real axis.

use super::{poly, TransferFunction};
use faer::c64;
use serde::{Deserialize, Serialize};

/// The closed-loop poles of `1 + k·L(s) = 0` for each gain, tracked as continuous branches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RootLocus {
    pub gains: Vec<f64>,
    /// `branches[i][j]` is pole i at `gains[j]`, as `[re, im]`.
    pub branches: Vec<Vec<[f64; 2]>>,
    pub breakaway: Vec<Breakaway>,
}

/// A point on the real axis where two branches meet, and the gain at which they do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Breakaway {
    pub s: f64,
    pub gain: f64,
}

/// The root locus of the open loop `l` (its delay ignored) over `gains`.
pub fn root_locus(l: &TransferFunction, gains: &[f64]) -> RootLocus {
    let mut branches: Vec<Vec<[f64; 2]>> = vec![Vec::with_capacity(gains.len()); l.order()];
    let mut previous: Option<Vec<c64>> = None;
    for &k in gains {
        let mut poles = poly::roots(&poly::add(l.den(), &poly::scale(l.num(), k)));
        if let Some(prev) = &previous {
            poles = match_nearest(prev, poles);
        }
        for (b, p) in branches.iter_mut().zip(&poles) {
            b.push([p.re, p.im]);
        }
        previous = Some(poles);
    }
    RootLocus {
        gains: gains.to_vec(),
        branches,
        breakaway: breakaway_points(l),
    }
}

/// Orders `next` so that each entry is the nearest unused one to the same entry of `prev`.
fn match_nearest(prev: &[c64], mut next: Vec<c64>) -> Vec<c64> {
    let mut out = Vec::with_capacity(prev.len());
    for p in prev {
        let Some(i) =
            (0..next.len()).min_by(|&a, &b| (next[a] - p).norm().total_cmp(&(next[b] - p).norm()))
        else {
            break;
        };
        out.push(next.swap_remove(i));
    }
    out.extend(next);
    out
}

/// Real s with dk/ds = 0 for k(s) = −den(s)/num(s) and k > 0: the roots of
/// num·den' − den·num' on the real axis.
pub fn breakaway_points(l: &TransferFunction) -> Vec<Breakaway> {
    let (n, d) = (l.num(), l.den());
    let cond = poly::add(
        &poly::mul(n, &poly::derivative(d)),
        &poly::scale(&poly::mul(d, &poly::derivative(n)), -1.0),
    );
    if cond.iter().all(|&c| c == 0.0) {
        return Vec::new();
    }
    poly::roots(&cond)
        .into_iter()
        .filter(|z| z.im == 0.0)
        .filter_map(|z| {
            let nv = poly::eval_real(n, z.re);
            let gain = -poly::eval_real(d, z.re) / nv;
            (nv != 0.0 && gain > 0.0).then_some(Breakaway { s: z.re, gain })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locus_of_a_type_one_pair_breaks_away_midway() {
        // L = 1/(s(s + 4)): poles meet at s = −2 for k = 4.
        let l = TransferFunction::new(vec![1.0], vec![1.0, 4.0, 0.0]).expect("valid");
        let b = breakaway_points(&l);
        assert_eq!(b.len(), 1);
        assert!((b[0].s + 2.0).abs() < 1e-12 && (b[0].gain - 4.0).abs() < 1e-12);
        let rl = root_locus(&l, &[0.0, 1.0, 4.0, 8.0]);
        assert_eq!(rl.branches.len(), 2);
        // At k = 8: s = −2 ± 2j, on the vertical line through the breakaway.
        for br in &rl.branches {
            assert!((br[3][0] + 2.0).abs() < 1e-9 && (br[3][1].abs() - 2.0).abs() < 1e-9);
        }
    }

    #[test]
    fn branches_are_continuous_across_gains() {
        let l = TransferFunction::new(vec![1.0, 3.0], vec![1.0, 3.0, 2.0, 0.0]).expect("valid");
        let gains: Vec<f64> = (0..200).map(|k| k as f64 * 0.05).collect();
        let rl = root_locus(&l, &gains);
        for br in &rl.branches {
            for w in br.windows(2) {
                let step = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
                assert!(step < 0.6, "jump of {step}");
            }
        }
    }
}
