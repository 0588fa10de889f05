//! The breakdown of one closed-loop step into its components, per instruction set
//! ([`peginsert_core::insertion::bench_api::breakdown`] has the method and its limits).
//!
//! Block 0 of the workload (8 cases) is run once with every 16th step's four right-hand-side
//! evaluations kept (424 states, spread over every phase of the window); then each component is
//! timed alone over those states, in runs of 8 states looped over 20 times each (so that a run's
//! inputs are in L1), best of `repeats`, by the process's CPU time. The figures are nanoseconds
//! per case-step (an evaluation's cost times 4), so that they read against the whole loop's. The
//! checksums of every component must be the same on every instruction set.

use peginsert_core::insertion::bench_api::{Component, Part, breakdown};
use peginsert_core::lanes::Isa;
use peginsert_core::{InsertionSetup, N_COLUMNS};

/// Prints the breakdown on every instruction set; false if some component's bits differ
/// between them.
pub fn report(setup: &InsertionSetup<'_>, rows: &[[f64; N_COLUMNS]], repeats: usize) -> bool {
    let detected = Isa::detect();
    let mut tables: Vec<(Isa, Vec<Component>)> = Vec::new();
    let mut coverage = None;
    for isa in super::isas() {
        Isa::select(isa);
        let (table, c) = breakdown(setup, rows, 0, 16, repeats, 20, &super::cpu_seconds)
            .expect("valid workload");
        coverage = Some(c);
        tables.push((isa, table));
    }
    Isa::select(detected);
    let c = coverage.expect("one ISA at least");
    println!(
        "\nbreakdown (block 0, 8 cases): {} of {} steps kept, {} evaluations, {} with a tip below \
         the top face; per evaluation on average, of the 8 corner-side pairs, {:.2} pass the reach test, {:.2} touch \
         in some lane, {:.2} are blended near an edge",
        c.steps,
        c.run_steps,
        c.evals,
        c.contact_evals,
        c.pairs_reachable,
        c.pairs_touching,
        c.pairs_blended
    );
    let head: Vec<String> = tables
        .iter()
        .map(|(i, _)| format!("{:>9}", i.name()))
        .collect();
    println!(
        "| component (ns per case-step) | {} | same bits |",
        head.join(" | ")
    );
    println!(
        "|---|{}---|",
        tables.iter().map(|_| "---:|").collect::<String>()
    );
    let mut same = true;
    let first = &tables[0].1;
    let mut sums = vec![0.0; tables.len()];
    for (r, row) in first.iter().enumerate() {
        if row.part == Part::Whole && r > 0 && first[r - 1].part != Part::Whole {
            let cells: Vec<String> = sums.iter().map(|s| format!("{s:>9.1}")).collect();
            println!("| **sum of the parts** | {} | |", cells.join(" | "));
        }
        let cells: Vec<String> = tables
            .iter()
            .map(|(_, t)| format!("{:>9.1}", t[r].ns_per_case_step))
            .collect();
        let identical = tables.iter().all(|(_, t)| t[r].checksum == row.checksum);
        same &= identical;
        if row.part != Part::Whole {
            for (s, (_, t)) in sums.iter_mut().zip(&tables) {
                *s += t[r].ns_per_case_step;
            }
        }
        let name = if row.part == Part::Whole {
            format!("**{}**", row.name)
        } else {
            row.name.to_owned()
        };
        println!(
            "| {name} | {} | {} |",
            cells.join(" | "),
            if identical { "yes" } else { "NO" }
        );
    }
    same
}
