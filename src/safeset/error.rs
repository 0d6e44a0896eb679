//! Why a safe set could not be computed or certified.

#[derive(Debug, thiserror::Error)]
pub enum RcisError {
    #[error(
        "the safe set of ({vhc}, {class}) is empty: {cause}. No command in [a_min, a_max] keeps any state of the ODD \
         inside it against the worst lead braking and disturbance; widen the ODD (h_max, v bounds), reduce the delay \
         or the disturbance bounds, or allow stronger braking (a_min)"
    )]
    Empty {
        vhc: String,
        class: String,
        cause: String,
    },
    #[error(
        "the iteration for ({vhc}, {class}) did not converge in {iterations} iterations ({rows} inequalities): the set \
         is not invariant and was not written; raise --max-iterations"
    )]
    NotConverged {
        vhc: String,
        class: String,
        iterations: usize,
        rows: usize,
    },
    #[error(
        "the iteration for ({vhc}, {class}) cannot converge: the rows it adds grew from one iteration to the next \
         {grew} times in the last {window} iterations (to {added} rows added at iteration {iteration}, {rows} \
         inequalities), where a converging iteration adds fewer rows each time; stopped, no file written. Each cycle \
         of look-ahead demands a larger gap than the last (the closed loop cannot catch up with the worst lead): in \
         the VHC file reduce `delay_steps` or the disturbance (`w_min_mps2`/`w_max_mps2`) or allow stronger braking \
         (`a_min_mps2`); in the ODD file raise the lead's lowest speed (`v_T_min_kmh`) or `safe_set_t_rel_s`"
    )]
    Ratchet {
        vhc: String,
        class: String,
        iteration: usize,
        added: usize,
        rows: usize,
        grew: usize,
        window: usize,
    },
    #[error(
        "cannot cut the lead speeds of ({vhc}, {class}) into {count} slabs: {reason} (`--slabs` of `cargo portcheck rcis`)"
    )]
    Slabs {
        vhc: String,
        class: String,
        count: usize,
        reason: String,
    },
    #[error("certificate failed for ({vhc}, {class}): {reason}")]
    Certificate {
        vhc: String,
        class: String,
        reason: String,
    },
    #[error("LP failure during {stage}: {detail}")]
    Lp { stage: String, detail: String },
}

impl RcisError {
    /// The iteration for `vhc` ran out of its `iterations` with `rows` inequalities.
    pub fn not_converged(
        vhc: &crate::config::vhc::Vhc,
        iterations: usize,
        rows: usize,
    ) -> RcisError {
        RcisError::NotConverged {
            vhc: vhc.name.clone(),
            class: vhc.class.to_string(),
            iterations,
            rows,
        }
    }
}
