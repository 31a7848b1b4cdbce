//! Range checks for every scene field. Each error names the dotted key, the value and the
//! valid range, so that the CLI and Python can show it unchanged.

use super::{CollisionSpec, FlowSpec, Init, Scene};
use crate::error::{Error, Result};

fn positive(field: &str, v: f64) -> Result<()> {
    if v > 0.0 && v.is_finite() { Ok(()) } else { Err(Error::param(field, v, "must be a finite number > 0")) }
}
fn non_negative(field: &str, v: f64) -> Result<()> {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(Error::param(field, v, "must be a finite number >= 0"))
    }
}
fn finite(field: &str, v: f64) -> Result<()> {
    if v.is_finite() { Ok(()) } else { Err(Error::param(field, v, "must be finite")) }
}
fn unit(field: &str, v: f64) -> Result<()> {
    if (0.0..=1.0).contains(&v) { Ok(()) } else { Err(Error::param(field, v, "must lie in [0, 1]")) }
}

/// Most species in a mixture (kinds are stored in a byte; the pair tables grow as the square).
pub const MAX_SPECIES: usize = 16;

/// Largest particle count: slots and ids are 32-bit.
pub const MAX_PARTICLES: usize = (u32::MAX - 1) as usize;

impl Scene {
    /// Checks every field's range and the consistency between sections.
    pub fn validate(&self) -> Result<()> {
        positive("box.length", self.domain.length)?;
        let n = self.particles.count;
        if n == 0 || n > MAX_PARTICLES {
            return Err(Error::param("particles.count", n, format!("must lie in [1, {MAX_PARTICLES}]")));
        }
        if self.particles.init == Init::Maxwell {
            non_negative("particles.temperature", self.particles.temperature)?;
        }
        match &self.flow {
            FlowSpec::Sine { alpha, period, .. } => {
                finite("flow.alpha", *alpha)?;
                positive("flow.period", *period)?;
            }
            FlowSpec::Cellular { speed, cells, oscillation, omega } => {
                finite("flow.speed", *speed)?;
                if *cells == 0 || cells % 2 == 1 || *cells > 1 << 20 {
                    return Err(Error::param(
                        "flow.cells",
                        cells,
                        "must be even and >= 2: for odd n, sin(n pi (x + L)/L) = -sin(n pi x/L), so \
                         the cellular flow is anti-periodic and does not fit a periodic box",
                    ));
                }
                finite("flow.oscillation", *oscillation)?;
                non_negative("flow.omega", *omega)?;
            }
            FlowSpec::Gridded { file, period, checksum, .. } => {
                if let Some(p) = period {
                    positive("flow.period", *p)?;
                }
                if let Some(c) = checksum
                    && (c.len() != 16 || !c.chars().all(|ch| ch.is_ascii_hexdigit()))
                {
                    return Err(Error::param(
                        "flow.checksum",
                        format!("\"{c}\""),
                        "must be the 16 hex digits of the field's checksum (sandstir info FILE)",
                    ));
                }
                if file.is_empty() && checksum.is_none() {
                    return Err(Error::param(
                        "flow.file",
                        "\"\"",
                        "a gridded flow needs a field file (HDF5 or NetCDF-4, docs/gridded.md), or \
                         from Python a sandstir.GriddedFlow handed to the simulation",
                    ));
                }
            }
            FlowSpec::Still {} => {}
            FlowSpec::Uniform { velocity } => {
                finite("flow.velocity[0]", velocity[0])?;
                finite("flow.velocity[1]", velocity[1])?;
            }
        }
        let tau = self.drag.tau;
        if tau.is_nan() || tau < 0.0 {
            return Err(Error::param("drag.tau", tau, "must be >= 0 (0 = tracers, inf = no drag)"));
        }
        self.validate_forces()?;
        self.validate_species()?;
        self.validate_collisions()?;
        positive("run.t_end", self.run.t_end)?;
        if let Some(dt) = self.run.dt.value() {
            positive("run.dt", dt)?;
            if dt > self.run.t_end {
                return Err(Error::param(
                    "run.dt",
                    dt,
                    format!("must not exceed run.t_end = {}", self.run.t_end),
                ));
            }
        }
        if let Some(e) = self.output.every.value() {
            positive("output.every", e)?;
        }
        if let Some(e) = self.output.snapshot_every.value() {
            positive("output.snapshot_every", e)?;
        }
        let pb = self.analysis.per_box;
        if !(pb > 0.0 && pb <= n as f64) {
            return Err(Error::param(
                "analysis.per_box",
                pb,
                format!("must lie in (0, particles.count = {n}]"),
            ));
        }
        let a = &self.analysis;
        positive("analysis.pair_spacings", a.pair_spacings)?;
        if !(1..=crate::analysis::clustering::pairs::MAX_BINS).contains(&a.pair_bins) {
            return Err(Error::param(
                "analysis.pair_bins",
                a.pair_bins,
                format!("must lie in 1..={}", crate::analysis::clustering::pairs::MAX_BINS),
            ));
        }
        if !(1..=64).contains(&a.scales_per_octave) {
            return Err(Error::param(
                "analysis.scales_per_octave",
                a.scales_per_octave,
                "must lie in 1..=64",
            ));
        }
        for (i, m) in a.record.iter().enumerate() {
            if a.record[..i].contains(m) {
                return Err(Error::param("analysis.record", m.column(), "is listed twice"));
            }
        }
        for (i, m) in a.snapshots.iter().enumerate() {
            if a.snapshots[..i].contains(m) {
                return Err(Error::param("analysis.snapshots", m.name(), "is listed twice"));
            }
        }
        Ok(())
    }

    /// beta or the density ratio, gravity, and what they need of tau and the initial state.
    fn validate_forces(&self) -> Result<()> {
        let d = &self.drag;
        match (d.beta, d.density_ratio) {
            (Some(_), Some(_)) => {
                return Err(Error::Inconsistent(
                    "drag: give beta or density_ratio, not both (beta = 3 / (1 + 2 density_ratio))".into(),
                ));
            }
            (Some(b), None) if !(0.0..=3.0).contains(&b) => {
                return Err(Error::param(
                    "drag.beta",
                    b,
                    "must lie in [0, 3] (0 heavy grains, 1 neutrally buoyant, 3 bubbles)",
                ));
            }
            (None, Some(r)) if r.is_nan() || r < 0.0 => {
                return Err(Error::param(
                    "drag.density_ratio",
                    r,
                    "must be >= 0 (rho_p / rho_f; inf allowed)",
                ));
            }
            _ => {}
        }
        if let Some(g) = self.forces.gravity {
            finite("forces.gravity[0]", g[0])?;
            finite("forces.gravity[1]", g[1])?;
        }
        let beta = d.added_mass();
        if let Some(g) = self.forces.gravity {
            // The largest speed gravity gives: the terminal tau |1 - beta| |g|, or |g| t_end in
            // free fall. Beyond 1e150 the energy <|v|^2> overflows.
            let reach = (1.0 - beta).abs() * g[0].hypot(g[1]) * d.tau.min(self.run.t_end);
            if reach > 1e150 {
                return Err(Error::param(
                    "forces.gravity",
                    format!("{g:?}"),
                    format!(
                        "would accelerate the particles to |v| = {reach:e} (|1 - beta| |g| min(tau, t_end)), \
                         beyond 1e150, where the energy overflows"
                    ),
                ));
            }
        }
        let beta = d.added_mass();
        if d.tau.is_infinite() && beta != 0.0 {
            return Err(Error::param(
                "drag.beta",
                beta,
                "must be 0 when drag.tau = inf: particles without drag fall freely under (1 - beta) g \
                 but sandstir has no integrator for the added-mass force alone; give a finite tau",
            ));
        }
        if self.particles.init == Init::SlowManifold && !(d.tau.is_finite()) {
            return Err(Error::param(
                "particles.init",
                "slow-manifold",
                "needs a finite drag.tau (the slow manifold is v = u + tau (...) to first order in tau)",
            ));
        }
        Ok(())
    }

    /// The `[[species]]` tables of a mixture (docs/model.md 3.8): each species' own keys, and
    /// the forces checks of `drag` applied to the tau and beta each species ends up with.
    fn validate_species(&self) -> Result<()> {
        let sp = &self.species;
        match sp.len() {
            0 => return Ok(()),
            1 => {
                return Err(Error::Inconsistent(
                    "species: a single [[species]] table is a scene of one kind; put its count in \
                     [particles] and its tau and beta in [drag] (a mixture needs two or more)"
                        .into(),
                ));
            }
            k if k > MAX_SPECIES => {
                return Err(Error::param("species", k, format!("at most {MAX_SPECIES} species")));
            }
            _ => {}
        }
        let total = sp.iter().map(|s| s.count).fold(0usize, usize::saturating_add);
        if total != self.particles.count {
            return Err(Error::Inconsistent(format!(
                "particles.count = {} but the species hold {total} particles; leave particles.count \
                 out of a mixture (it is the sum of the species' counts) or make them agree",
                self.particles.count
            )));
        }
        let hard_disk = matches!(self.collisions, CollisionSpec::HardDisk { .. });
        for (k, s) in sp.iter().enumerate() {
            let key = |f: &str| format!("species[{k}].{f}");
            let plain = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
            if s.name.is_empty() || !s.name.chars().all(plain) {
                return Err(Error::param(
                    &key("name"),
                    format!("{:?}", s.name),
                    "must be a non-empty name of letters, digits, '_' and '-' (it names series columns)",
                ));
            }
            if sp[..k].iter().any(|o| o.name == s.name) {
                return Err(Error::param(&key("name"), &s.name, "is the name of an earlier species"));
            }
            if s.count == 0 {
                return Err(Error::param(&key("count"), 0, "must be >= 1"));
            }
            let tau = s.tau.unwrap_or(self.drag.tau);
            if tau.is_nan() || tau <= 0.0 {
                return Err(Error::param(
                    &key("tau"),
                    tau,
                    "must be > 0 (inf = no drag): tracers (tau = 0) carry no velocity and cannot \
                     be one species of a mixture; run them in a scene of their own",
                ));
            }
            match (s.beta, s.density_ratio) {
                (Some(_), Some(_)) => {
                    return Err(Error::Inconsistent(format!(
                        "species[{k}]: give beta or density_ratio, not both"
                    )));
                }
                (Some(b), None) if !(0.0..=3.0).contains(&b) => {
                    return Err(Error::param(&key("beta"), b, "must lie in [0, 3]"));
                }
                (None, Some(r)) if r.is_nan() || r < 0.0 => {
                    return Err(Error::param(&key("density_ratio"), r, "must be >= 0 (inf allowed)"));
                }
                _ => {}
            }
            positive(&key("mass"), s.mass)?;
            if let Some(d) = s.diameter {
                positive(&key("diameter"), d)?;
                if !hard_disk {
                    return Err(Error::Inconsistent(format!(
                        "species[{k}].diameter only applies to collisions.model = \"hard-disk\""
                    )));
                }
            }
            if let Some(t) = s.temperature {
                non_negative(&key("temperature"), t)?;
            }
            if let Some(row) = &s.restitution {
                if row.len() != sp.len() {
                    return Err(Error::param(
                        &key("restitution"),
                        format!("{row:?}"),
                        format!("must hold one coefficient per species ({})", sp.len()),
                    ));
                }
                for (j, r) in row.iter().enumerate() {
                    unit(&format!("species[{k}].restitution[{j}]"), *r)?;
                    if let Some(back) = sp[j].restitution.as_ref().and_then(|o| o.get(k))
                        && back != r
                    {
                        return Err(Error::Inconsistent(format!(
                            "species[{k}].restitution[{j}] = {r} but species[{j}].restitution[{k}] = \
                             {back}: the restitution of a pair is one number"
                        )));
                    }
                }
            }
            // The drag checks on the species as the engine flies it.
            let view = self.species_scene(k);
            view.validate_forces().map_err(|e| match e {
                Error::Parameter { field, value, expected } => Error::Parameter {
                    field: field.replace("drag.", &format!("species[{k}].")),
                    value,
                    expected,
                },
                other => other,
            })?;
        }
        Ok(())
    }

    fn validate_collisions(&self) -> Result<()> {
        let (restitution, tc, cells) = match &self.collisions {
            CollisionSpec::None {} => return Ok(()),
            CollisionSpec::FixedRate { tau_c, restitution, radius, tc, .. } => {
                positive("collisions.tau_c", *tau_c)?;
                if let Some(r) = radius.value() {
                    positive("collisions.radius", r)?;
                }
                (*restitution, *tc, None)
            }
            CollisionSpec::HardDisk {
                tau_c,
                diameter,
                reference_temperature,
                restitution,
                cells,
                tc,
                ..
            } => {
                match (tau_c, diameter) {
                    (Some(t), None) => positive("collisions.tau_c", *t)?,
                    (None, Some(d)) => positive("collisions.diameter", *d)?,
                    _ => {
                        return Err(Error::Inconsistent(
                            "collisions: the hard-disk model needs exactly one of `tau_c` (mean free \
                             time at the reference temperature) and `diameter`"
                                .into(),
                        ));
                    }
                }
                if let Some(t) = reference_temperature {
                    positive("collisions.reference_temperature", *t)?;
                    if diameter.is_some() {
                        return Err(Error::Inconsistent(
                            "collisions.reference_temperature only applies together with tau_c".into(),
                        ));
                    }
                }
                (*restitution, *tc, cells.value())
            }
            CollisionSpec::Maxwell { tau_c, restitution, cells, tc, .. } => {
                positive("collisions.tau_c", *tau_c)?;
                (*restitution, *tc, cells.value())
            }
        };
        unit("collisions.restitution", restitution)?;
        if let Some(tc) = tc {
            non_negative("collisions.tc", tc)?;
        }
        if let Some(c) = cells
            && (c == 0 || c > 8192)
        {
            return Err(Error::param(
                "collisions.cells",
                c,
                "must lie in [1, 8192] (cells per side; 8192^2 cells already take 0.5 GB of index)",
            ));
        }
        if self.drag.tau == 0.0 && !self.is_mixture() {
            return Err(Error::Inconsistent(
                "collisions need particles with a velocity of their own, but drag.tau = 0 makes them \
                 tracers that always move with the fluid; use tau > 0 or collisions.model = \"none\""
                    .into(),
            ));
        }
        Ok(())
    }
}
