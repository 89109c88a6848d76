//! `railopt doe`: the orthogonal-array catalogue, array selection for a set of
//! level counts, and the crossed design of a study (built by the study plan
//! itself, so it is the design the study runs).
//!
//! Level codes are printed 1-based (1..q), as in Taguchi tables; the library
//! works with 0-based codes.

use anyhow::Context;
use clap::ArgGroup;
use railopt_doe::catalogue;
use railopt_doe::design::Design;
use railopt_doe::select::{self, Assignment};
use serde_json::{Value, json};

/// Arguments of `railopt doe`.
#[derive(Debug, clap::Args)]
#[command(group(
    ArgGroup::new("mode")
        .required(true)
        .args(["list", "array", "levels", "crossed"])
))]
pub struct Args {
    /// List the catalogue of orthogonal arrays with their sizes.
    #[arg(long)]
    pub list: bool,
    /// Print one array as rows of level codes 1..q (e.g. L27, L16(4^5), L18.2.1.3.7).
    #[arg(long, value_name = "NAME")]
    pub array: Option<String>,
    /// Choose the smallest array for factors with these level counts and show
    /// the column assignment and dummy levels (e.g. 3,4,4).
    #[arg(long, value_name = "N,N,...", value_delimiter = ',')]
    pub levels: Option<Vec<usize>>,
    /// Print the crossed design of a study (default: the embedded default
    /// study, inner L16(4^4) × outer L16(4^5)) in physical units.
    #[arg(long)]
    pub crossed: bool,
    /// With --crossed: the study config (TOML) whose crossed design to print.
    #[arg(long, value_name = "FILE", requires = "crossed")]
    pub config: Option<std::path::PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `railopt doe`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.list {
        list(args.json)
    } else if let Some(name) = &args.array {
        array(name, args.json)
    } else if let Some(levels) = &args.levels {
        levels_cmd(levels, args.json)
    } else if args.crossed {
        crossed(args.config.as_deref(), args.json)
    } else {
        anyhow::bail!("give one of --list, --array NAME, --levels N,N,..., --crossed")
    }
}

fn print_json(v: &Value) -> anyhow::Result<()> {
    let mut out = String::new();
    write_json(v, 0, &mut out)?;
    println!("{out}");
    Ok(())
}

/// Indented JSON in which arrays of plain values (a row of codes) stay on one line.
fn write_json(v: &Value, indent: usize, out: &mut String) -> anyhow::Result<()> {
    let pad = |n: usize| "  ".repeat(n);
    match v {
        Value::Array(items) if items.iter().all(|x| !x.is_array() && !x.is_object()) => {
            out.push_str(&serde_json::to_string(v)?);
        }
        Value::Array(items) => {
            out.push_str("[\n");
            for (i, x) in items.iter().enumerate() {
                out.push_str(&pad(indent + 1));
                write_json(x, indent + 1, out)?;
                out.push_str(if i + 1 < items.len() { ",\n" } else { "\n" });
            }
            out.push_str(&pad(indent));
            out.push(']');
        }
        Value::Object(map) if map.values().all(|x| !x.is_array() && !x.is_object()) => {
            out.push_str(&serde_json::to_string(v)?);
        }
        Value::Object(map) => {
            out.push_str("{\n");
            for (i, (k, x)) in map.iter().enumerate() {
                out.push_str(&pad(indent + 1));
                out.push_str(&serde_json::to_string(k)?);
                out.push_str(": ");
                write_json(x, indent + 1, out)?;
                out.push_str(if i + 1 < map.len() { ",\n" } else { "\n" });
            }
            out.push_str(&pad(indent));
            out.push('}');
        }
        _ => out.push_str(&serde_json::to_string(v)?),
    }
    Ok(())
}

fn list(as_json: bool) -> anyhow::Result<()> {
    let entries = catalogue::list();
    if as_json {
        let v: Vec<Value> = entries
            .iter()
            .map(|e| {
                json!({
                    "name": e.name, "short": e.short, "runs": e.runs,
                    "columns": e.levels.len(), "levels": e.levels, "source": e.source,
                })
            })
            .collect();
        return print_json(&Value::Array(v));
    }
    println!("{:<16} {:>5} {:>8}  source", "array", "runs", "columns");
    for e in &entries {
        println!(
            "{:<16} {:>5} {:>8}  {}",
            e.name,
            e.runs,
            e.levels.len(),
            e.source
        );
    }
    Ok(())
}

fn codes_line(row: &[usize]) -> String {
    row.iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

fn array(name: &str, as_json: bool) -> anyhow::Result<()> {
    let oa = catalogue::get(name)?;
    if as_json {
        return print_json(&json!({
            "name": oa.name(), "runs": oa.runs(), "levels": oa.levels(),
            "rows": oa.rows_one_based(),
        }));
    }
    println!(
        "{} ({} runs, {} columns)",
        oa.name(),
        oa.runs(),
        oa.columns()
    );
    for (i, r) in oa.rows_one_based().iter().enumerate() {
        println!("{:>4}  {}", i + 1, codes_line(r));
    }
    Ok(())
}

fn one_based(v: &[usize]) -> Vec<usize> {
    v.iter().map(|c| c + 1).collect()
}

fn factor_columns(a: &Assignment, f: usize) -> Vec<usize> {
    match a.merged[f] {
        Some(t) => t.to_vec(),
        None => vec![a.columns[f]],
    }
}

fn levels_cmd(levels: &[usize], as_json: bool) -> anyhow::Result<()> {
    let a = select::select(levels).with_context(|| format!("no design for levels {levels:?}"))?;
    let design_rows: Vec<Vec<usize>> = a.design_rows().iter().map(|r| one_based(r)).collect();
    if as_json {
        let assignment: Vec<Value> = (0..a.factors())
            .map(|f| {
                json!({
                    "factor": f + 1, "levels": a.levels[f],
                    "columns": one_based(&factor_columns(&a, f)),
                    "merged": a.merged[f].is_some(),
                })
            })
            .collect();
        let dummy: Vec<Value> = (0..a.factors())
            .filter_map(|f| {
                a.dummy[f].as_ref().map(|d| {
                    json!({
                        "factor": f + 1, "factor_levels": d.factor_levels,
                        "column_levels": d.column_levels, "map": one_based(&d.map),
                        "repeated": one_based(&d.repeated_levels()),
                    })
                })
            })
            .collect();
        return print_json(&json!({
            "name": a.array.name(), "runs": a.array.runs(), "levels": a.array.levels(),
            "rows": a.array.rows_one_based(), "assignment": assignment, "dummy": dummy,
            "design_rows": design_rows,
        }));
    }
    println!("{} ({} runs)", a.array.name(), a.array.runs());
    for f in 0..a.factors() {
        let cols = one_based(&factor_columns(&a, f));
        let place = if a.merged[f].is_some() {
            format!(
                "columns {} merged (4 levels = 2·c{} + c{})",
                codes_line(&cols),
                cols[0],
                cols[1]
            )
        } else {
            format!("column {}", cols[0])
        };
        let dummy = a.dummy[f].as_ref().map_or(String::new(), |d| {
            format!(
                ", dummy level: codes 1..{} -> levels {} (level {} repeated)",
                d.column_levels,
                codes_line(&one_based(&d.map)),
                codes_line(&one_based(&d.repeated_levels()))
            )
        });
        println!("factor {} ({} levels): {place}{dummy}", f + 1, a.levels[f]);
    }
    println!("runs (factor levels):");
    for (i, r) in design_rows.iter().enumerate() {
        println!("{:>4}  {}", i + 1, codes_line(r));
    }
    Ok(())
}

fn design_json(d: &Design) -> Value {
    let a = d.assignment();
    let factors: Vec<Value> = d
        .factors()
        .iter()
        .enumerate()
        .map(|(i, f)| {
            json!({
                "name": f.name, "unit": f.unit, "levels": f.levels,
                "columns": one_based(&factor_columns(a, i)),
                "dummy_map": d.dummy(i).map(|m| one_based(&m.map)),
                "run_counts": d.level_counts(i),
            })
        })
        .collect();
    let rows: Vec<Vec<usize>> = d.runs().iter().map(|r| one_based(r)).collect();
    let values: Vec<Vec<f64>> = (0..d.run_count()).map(|r| d.values(r)).collect();
    json!({
        "array": d.array_name(), "runs": d.run_count(), "factors": factors,
        "rows": rows, "values": values,
    })
}

fn print_design(title: &str, d: &Design) {
    let columns: Vec<usize> = (0..d.factors().len())
        .flat_map(|i| factor_columns(d.assignment(), i))
        .map(|c| c + 1)
        .collect();
    println!(
        "{title}: {} runs on {}, columns {}",
        d.run_count(),
        d.array_name(),
        codes_line(&columns)
    );
    let header: Vec<String> = d
        .factors()
        .iter()
        .map(|f| format!("{} [{}]", f.name, f.unit))
        .collect();
    println!("{:>4}  {}", "run", header.join("  "));
    for r in 0..d.run_count() {
        let cells: Vec<String> = d
            .levels_of_run(r)
            .iter()
            .zip(&header)
            .map(|(l, h)| format!("{:>w$}", l.display(), w = h.chars().count()))
            .collect();
        println!("{:>4}  {}", r + 1, cells.join("  "));
    }
    for (i, f) in d.factors().iter().enumerate() {
        if let Some(m) = d.dummy(i) {
            let names: Vec<String> = m.map.iter().map(|&l| f.levels[l].display()).collect();
            println!(
                "      {}: {} levels in a {}-level column, codes 1..{} -> {} (runs per level {:?})",
                f.name,
                m.factor_levels,
                m.column_levels,
                m.column_levels,
                names.join(", "),
                d.level_counts(i)
            );
        }
    }
}

fn crossed(config: Option<&std::path::Path>, as_json: bool) -> anyhow::Result<()> {
    let plan = railopt_planner::config_file::read_config(config)?
        .config
        .check()?;
    let c = plan.crossed_design();
    if as_json {
        let names: Vec<String> = c.factors().iter().map(|f| f.name.clone()).collect();
        let combos: Vec<Value> = c
            .combinations()
            .map(|run| {
                let values: serde_json::Map<String, Value> = names
                    .iter()
                    .cloned()
                    .zip(c.values(run).into_iter().map(Value::from))
                    .collect();
                json!({ "inner": run.inner + 1, "outer": run.outer + 1, "values": values })
            })
            .collect();
        return print_json(&json!({
            "inner": design_json(&c.inner), "outer": design_json(&c.outer),
            "runs": c.len(), "combinations": combos,
        }));
    }
    print_design("inner (control) array", &c.inner);
    println!();
    print_design("outer (noise) array", &c.outer);
    println!();
    println!(
        "{} evaluations: every inner run under every outer run ({} × {}); --json lists them all",
        c.len(),
        c.inner.run_count(),
        c.outer.run_count()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compact_json_parses_back_to_the_same_value() {
        let oa = catalogue::get("L18").expect("L18");
        let v = json!({
            "name": oa.name(), "runs": oa.runs(), "levels": oa.levels(),
            "rows": oa.rows_one_based(), "nested": [{"a": [1, 2]}, {"b": null}],
        });
        let mut out = String::new();
        write_json(&v, 0, &mut out).expect("write");
        let back: Value = serde_json::from_str(&out).expect("valid JSON");
        assert_eq!(back, v);
        // A row of codes stays on one line.
        assert!(out.contains("[1,1,1,1,1,1,1,1]"));
    }

    #[test]
    fn bad_requests_are_errors() {
        let args = |array: Option<&str>, levels: Option<Vec<usize>>| Args {
            list: false,
            array: array.map(str::to_string),
            levels,
            crossed: false,
            config: None,
            json: true,
        };
        assert!(run(args(Some("L7"), None)).is_err());
        assert!(run(args(None, Some(vec![3, 0]))).is_err());
        assert!(run(args(None, Some(vec![11]))).is_err());
        assert!(run(args(None, Some(vec![]))).is_err());
    }
}
