//! Collisions in a mixture of species (docs/model.md 3.8): unequal masses, a restitution per
//! pair of species, and for hard disks a diameter per species.
//!
//! **Layout.** The slots of species s are one contiguous range, `starts[s]..starts[s + 1]`,
//! for the whole run: the initial state numbers particles species by species, and the
//! periodic reorder of the collision models sorts by cell *within* each species (the cell
//! order, stably partitioned by species). So the species of a slot never changes, the free
//! flight of a species runs on a contiguous range with the kernels of a single species, and
//! the collision step reads the species of a slot from a byte column built once.
//!
//! **Rule.** With g = v_i - v_j, the normal n and masses m_i, m_j, momentum conservation and
//! (g'.n) = -r (g.n) give v_i' = v_i - (1 + r) m_j/(m_i + m_j) (g.n) n and v_j' = v_j +
//! (1 + r) m_i/(m_i + m_j) (g.n) n; the kinetic energy lost is (1 - r^2)/2 mu (g.n)^2 with
//! the reduced mass mu = m_i m_j/(m_i + m_j). Equal masses give [`super::collide`]'s rule.

use crate::cells::permute_local;
use crate::particles::Particles;

/// The pair tables and the slot layout of a mixture.
#[derive(Clone, Debug)]
pub struct Mix {
    /// Species of each slot.
    kind: Vec<u8>,
    /// First slot of each species, and N at the end.
    starts: Vec<usize>,
    /// Number of species.
    s: usize,
    /// At `a * s + b`: m_b/(m_a + m_b), the share of the impulse taken by a particle of
    /// species a that collides with one of species b.
    share: Vec<f64>,
    /// At `a * s + b`: the reduced mass m_a m_b/(m_a + m_b).
    reduced: Vec<f64>,
    /// At `a * s + b`: the restitution r_ab.
    restitution: Vec<f64>,
    /// At `a * s + b`: the hard-disk total cross-section d_a + d_b (a length in 2D); empty for
    /// the models that have no diameter.
    cross: Vec<f64>,
    /// The largest cross-section of any pair (the majorant of NTC's acceptance).
    max_cross: f64,
    /// The reorder's permutation and its inverse (work columns).
    perm: Vec<u32>,
    inv: Vec<u32>,
}

impl Mix {
    /// A mixture of `counts.len()` species with these counts and masses, the symmetric
    /// restitution matrix `restitution[a][b]`, and, for hard disks, the diameters.
    pub fn new(counts: &[usize], masses: &[f64], restitution: &[Vec<f64>], diameters: Option<&[f64]>) -> Mix {
        let s = counts.len();
        assert!(s <= 256 && masses.len() == s && restitution.len() == s, "one entry per species");
        let mut starts = vec![0];
        let mut kind = Vec::with_capacity(counts.iter().sum());
        for (k, &c) in counts.iter().enumerate() {
            kind.resize(kind.len() + c, k as u8);
            starts.push(kind.len());
        }
        let table = |f: &dyn Fn(usize, usize) -> f64| -> Vec<f64> {
            (0..s * s).map(|ab| f(ab / s, ab % s)).collect()
        };
        let share = table(&|a, b| masses[b] / (masses[a] + masses[b]));
        let reduced = table(&|a, b| masses[a] * masses[b] / (masses[a] + masses[b]));
        let restitution = table(&|a, b| restitution[a][b]);
        let cross = diameters.map_or_else(Vec::new, |d| table(&|a, b| d[a] + d[b]));
        let max_cross = cross.iter().copied().fold(0.0, f64::max);
        Mix {
            kind,
            starts,
            s,
            share,
            reduced,
            restitution,
            cross,
            max_cross,
            perm: Vec::new(),
            inv: Vec::new(),
        }
    }

    /// The table index of the pair of slots (i, j).
    #[inline(always)]
    pub fn pair(&self, i: usize, j: usize) -> (usize, usize) {
        let (a, b) = (self.kind[i] as usize, self.kind[j] as usize);
        (a * self.s + b, b * self.s + a)
    }
    /// The restitution of a pair.
    #[inline(always)]
    pub fn restitution(&self, ij: usize) -> f64 {
        self.restitution[ij]
    }
    /// The hard-disk cross-section d_a + d_b of a pair.
    #[inline(always)]
    pub fn cross(&self, ij: usize) -> f64 {
        self.cross[ij]
    }
    /// The largest hard-disk cross-section.
    pub fn max_cross(&self) -> f64 {
        self.max_cross
    }

    /// The collision rule with unequal masses (module docs) for the pair `(ij, ji)` from
    /// [`Mix::pair`]. Returns the kinetic energy lost, (1 - r^2)/2 mu (g.n)^2.
    #[inline(always)]
    pub fn collide(
        &self,
        (ij, ji): (usize, usize),
        vi: &mut [f64; 2],
        vj: &mut [f64; 2],
        n: [f64; 2],
        r: f64,
    ) -> f64 {
        let gn = (vi[0] - vj[0]) * n[0] + (vi[1] - vj[1]) * n[1];
        let k = (1.0 + r) * gn;
        let (ki, kj) = (k * self.share[ij], k * self.share[ji]);
        vi[0] -= ki * n[0];
        vi[1] -= ki * n[1];
        vj[0] += kj * n[0];
        vj[1] += kj * n[1];
        0.5 * (1.0 - r * r) * self.reduced[ij] * gn * gn
    }

    /// Reorders the particles by cell within each species: `order` lists the slots by cell
    /// (as built by the cell index); the state is permuted to that order stably partitioned by
    /// species, and `order` is rewritten to list the new slots, still by cell. `work` is a u32
    /// column whose contents are lost.
    pub(crate) fn reorder(&mut self, p: &mut Particles, order: &mut [u32], work: &mut [u32]) {
        let n = order.len();
        self.perm.resize(n, 0);
        self.inv.resize(n, 0);
        let mut next = self.starts.clone();
        for &o in order.iter() {
            let k = self.kind[o as usize] as usize;
            self.perm[next[k]] = o;
            next[k] += 1;
        }
        permute_local(p, &self.perm, work);
        for (m, &o) in self.perm.iter().enumerate() {
            self.inv[o as usize] = m as u32;
        }
        for o in order.iter_mut() {
            *o = self.inv[*o as usize];
        }
    }

    /// Memory held, in bytes.
    pub fn bytes(&self) -> usize {
        self.kind.capacity() + 4 * (self.perm.capacity() + self.inv.capacity())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collide::collide;
    use crate::rng::{Purpose, stream};

    /// docs/model.md T3.6: momentum sum m_i v_i exact to rounding, energy lost
    /// (1 - r^2)/2 mu (g.n)^2, normal relative velocity reversed and scaled by r; equal masses
    /// give the single-species rule. Velocities O(10) and masses in [0.1, 10]: 1e-11 is about
    /// 100 ulp of the largest term.
    #[test]
    fn unequal_mass_rule() {
        let mut rng = stream(11, Purpose::Analysis, 0, 0);
        for _ in 0..10_000 {
            let (m0, m1) = (0.1 + 9.9 * rng.uniform(), 0.1 + 9.9 * rng.uniform());
            let r = rng.uniform();
            let mix = Mix::new(&[1, 1], &[m0, m1], &[vec![r, r], vec![r, r]], None);
            let phi = rng.uniform();
            let n = [crate::fastmath::cos_2pi(phi), crate::fastmath::sin_2pi(phi)];
            let (a, b) =
                ([20.0 * rng.uniform() - 10.0, 20.0 * rng.uniform() - 10.0], [rng.uniform(), -rng.uniform()]);
            let (mut vi, mut vj) = (a, b);
            let gn = (a[0] - b[0]) * n[0] + (a[1] - b[1]) * n[1];
            let ke = |v: [f64; 2], w: [f64; 2]| {
                0.5 * m0 * (v[0] * v[0] + v[1] * v[1]) + 0.5 * m1 * (w[0] * w[0] + w[1] * w[1])
            };
            let lost = mix.collide(mix.pair(0, 1), &mut vi, &mut vj, n, r);
            for d in 0..2 {
                assert!((m0 * vi[d] + m1 * vj[d] - (m0 * a[d] + m1 * b[d])).abs() < 1e-11);
            }
            assert!((ke(a, b) - ke(vi, vj) - lost).abs() < 1e-10);
            let gn1 = (vi[0] - vj[0]) * n[0] + (vi[1] - vj[1]) * n[1];
            assert!((gn1 + r * gn).abs() < 1e-11);
        }
        // Equal masses: the single-species rule to rounding (the factor 2 m/(2m) = 1/2 is exact).
        let mix = Mix::new(&[1, 1], &[2.5, 2.5], &[vec![0.7; 2], vec![0.7; 2]], None);
        let (mut a, mut b) = ([1.0, -2.0], [0.3, 0.9]);
        let (mut c, mut d) = (a, b);
        let n = [0.6, 0.8];
        mix.collide(mix.pair(0, 1), &mut a, &mut b, n, 0.7);
        collide(&mut c, &mut d, n, 0.7);
        assert_eq!((a, b), (c, d));
    }

    /// The reorder keeps every species on its own slots and lists the same particles by cell.
    #[test]
    fn reorder_keeps_species_blocks() {
        let mut rng = stream(5, Purpose::Analysis, 0, 0);
        let counts = [300, 500, 200];
        let n: usize = counts.iter().sum();
        let mut mix = Mix::new(&counts, &[1.0, 2.0, 3.0], &vec![vec![1.0; 3]; 3], None);
        let mut p = Particles { length: 1.0, ..Default::default() };
        for i in 0..n {
            p.x.push(rng.uniform());
            p.y.push(rng.uniform());
            p.vx.push(i as f64);
            p.vy.push(0.0);
            p.id.push(i as u32);
        }
        let mut grid = crate::cells::CellGrid::new(8, 1.0);
        let (mut order, mut keys) = (Vec::new(), Vec::new());
        grid.index(&p, &mut order, &mut keys);
        let cell_of = |p: &Particles, slot: u32| grid.cell_of(p.x[slot as usize], p.y[slot as usize]);
        let before: Vec<(usize, u32)> = order.iter().map(|&o| (cell_of(&p, o), p.id[o as usize])).collect();
        let mut work = vec![0; n];
        mix.reorder(&mut p, &mut order, &mut work);
        let after: Vec<(usize, u32)> = order.iter().map(|&o| (cell_of(&p, o), p.id[o as usize])).collect();
        assert_eq!(before, after, "the index lists the same particles, cell by cell");
        let mut start = 0;
        for (k, &c) in counts.iter().enumerate() {
            let ids = &p.id[start..start + c];
            assert!(ids.iter().all(|&id| (id as usize) >= start && (id as usize) < start + c), "species {k}");
            let cells: Vec<usize> = (start..start + c).map(|s| cell_of(&p, s as u32)).collect();
            assert!(cells.windows(2).all(|w| w[0] <= w[1]), "species {k} sorted by cell");
            start += c;
        }
        assert!(p.vx.iter().zip(&p.id).all(|(v, &id)| *v == id as f64), "columns moved together");
    }
}
