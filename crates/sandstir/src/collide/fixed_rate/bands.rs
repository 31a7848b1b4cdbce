//! Bands of whole rows of cells, coloured alternately so that the bands of one colour can be
//! swept in parallel (see the module doc of [`super`]).

/// Target height of a band, in rows of cells.
const BAND_ROWS: usize = 8;

/// Rows `rows.0..rows.1` of cells, swept by one task with stream `index`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Band {
    pub(super) index: u64,
    pub(super) rows: (usize, usize),
}

/// Bands of about BAND_ROWS full rows, grouped by colour. With an even number of bands (>= 2)
/// and every band at least two rows high, two bands of one colour are separated by a whole
/// band, so their stencils (band plus a one-row ring) are disjoint. Fewer than four rows: one
/// band, swept serially.
pub(super) fn make_bands(n: usize) -> Vec<Vec<Band>> {
    if n < 4 {
        return vec![vec![Band { index: 0, rows: (0, n) }]];
    }
    let nb = (2 * (n / (2 * BAND_ROWS))).max(2);
    let edge = |k: usize| k * n / nb;
    let mut colours = vec![Vec::new(); 2];
    for b in 0..nb {
        colours[b % 2].push(Band { index: b as u64, rows: (edge(b), edge(b + 1)) });
    }
    colours
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_colour_bands_have_disjoint_stencils() {
        for n in [1usize, 3, 4, 5, 7, 16, 17, 33, 64, 577] {
            let bands = make_bands(n);
            for colour in &bands {
                let mut owner = vec![usize::MAX; n];
                for (k, b) in colour.iter().enumerate() {
                    if n >= 4 {
                        assert!(b.rows.1 - b.rows.0 >= 2, "band too thin at n = {n}");
                    }
                    // Stencil rows of the band: its rows and one more on each side.
                    let ring = usize::from(n >= 4);
                    for r in b.rows.0 + n - ring..b.rows.1 + n + ring {
                        let r = r % n;
                        assert!(owner[r] == usize::MAX || owner[r] == k, "overlap at n = {n}");
                        owner[r] = k;
                    }
                }
            }
            let mut rows: Vec<usize> = bands.iter().flatten().flat_map(|b| b.rows.0..b.rows.1).collect();
            rows.sort_unstable();
            assert_eq!(rows, (0..n).collect::<Vec<_>>(), "bands cover every row once at n = {n}");
        }
    }
}
