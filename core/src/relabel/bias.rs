//! The selection rule of S^bias_{n,m}: which of the m candidate plans to keep.

use std::cmp::Ordering;

/// Indices of the candidates S^bias keeps, given every candidate's return, in
/// ascending order.
///
/// The rule of the published code (`np.unique(ret, return_index=True)`, then
/// the last n): keep the candidates with the n largest *distinct* returns,
/// for each distinct value its first occurrence (lowest index). When fewer
/// than n distinct values exist, keep the n largest returns instead, equal
/// returns taken lower index first (numpy's unstable argsort leaves that tie
/// order open). When `returns.len() <= n` every candidate is kept. The result
/// always has `min(n, returns.len())` entries. Values are compared with
/// `f64::total_cmp` for ordering and `==` for distinctness (NaN never occurs:
/// rewards of finite inputs are finite).
pub fn select_biased(returns: &[f64], n: usize) -> Vec<usize> {
    let m = returns.len();
    if m <= n {
        return (0..m).collect();
    }
    let mut order: Vec<usize> = (0..m).collect();
    // largest return first, lower index first among equals
    order.sort_unstable_by(|&a, &b| match returns[b].total_cmp(&returns[a]) {
        Ordering::Equal => a.cmp(&b),
        o => o,
    });
    let mut keep = Vec::with_capacity(n);
    let mut last: Option<f64> = None;
    for &i in &order {
        if last != Some(returns[i]) {
            keep.push(i);
            last = Some(returns[i]);
            if keep.len() == n {
                break;
            }
        }
    }
    if keep.len() < n {
        keep.clear();
        keep.extend_from_slice(&order[..n]);
    }
    keep.sort_unstable();
    keep
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_first_occurrences_of_the_largest_distinct_values() {
        // distinct values: 1 (idx 0), 2 (idx 1), 3 (idx 2, first of 2 and 5), 5 (idx 4)
        let r = [1.0, 2.0, 3.0, 2.0, 5.0, 3.0];
        assert_eq!(select_biased(&r, 1), vec![4]);
        assert_eq!(select_biased(&r, 2), vec![2, 4]);
        assert_eq!(select_biased(&r, 3), vec![1, 2, 4]);
        assert_eq!(select_biased(&r, 4), vec![0, 1, 2, 4]);
        // 4 distinct values < 5: the 5 largest returns, ties lower index first
        assert_eq!(select_biased(&r, 5), vec![1, 2, 3, 4, 5]);
        assert_eq!(select_biased(&r, 6), vec![0, 1, 2, 3, 4, 5]);
        assert_eq!(select_biased(&r, 60), vec![0, 1, 2, 3, 4, 5]);
    }

    #[test]
    fn mirrors_numpy_by_hand() {
        // ret = [0.5, 0.7, 0.5, 0.9, 0.7, 0.1]; np.unique -> u = [0.1, 0.5, 0.7, 0.9],
        // ui = [5, 0, 1, 3]; n = 3 -> ui[-3:] = [0, 1, 3].
        let r = [0.5, 0.7, 0.5, 0.9, 0.7, 0.1];
        assert_eq!(select_biased(&r, 3), vec![0, 1, 3]);
        // n = 2 -> ui[-2:] = [1, 3]
        assert_eq!(select_biased(&r, 2), vec![1, 3]);
        // n = 5 > 4 distinct: argsort(ret)[-5:] drops only the smallest (index 5)
        assert_eq!(select_biased(&r, 5), vec![0, 1, 2, 3, 4]);
        // all equal, fewer distinct than n: the first n indices
        assert_eq!(select_biased(&[2.0; 5], 3), vec![0, 1, 2]);
        assert_eq!(select_biased(&[], 3), Vec::<usize>::new());
    }
}
