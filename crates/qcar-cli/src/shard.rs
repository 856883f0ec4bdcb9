//! `--shard`: one contiguous block of a study's values or of a sweep's frequencies, so a
//! big job splits across the array jobs of an existing batch scheduler; `qcar merge`
//! (merge.rs) joins the blocks' outputs in order.
//!
//! The shard is given as `K/N` (1 <= K <= N), or read from the scheduler with `auto`:
//! Slurm job arrays (`SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_MIN`, `SLURM_ARRAY_TASK_STEP`,
//! `SLURM_ARRAY_TASK_COUNT`) and Kubernetes indexed Jobs (`JOB_COMPLETION_INDEX`, 0-based;
//! Kubernetes does not tell a pod the number of completions, so there it is
//! `--shard auto/N`).

use crate::Failure;

/// Shard `index` (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

const EXAMPLES: &str = "e.g. --shard 3/8, or --shard auto in a Slurm array job, --shard auto/8 in a Kubernetes indexed Job";

impl Shard {
    /// Parses `--shard TEXT`, reading the process environment for `auto`.
    pub fn from_arg(text: &str) -> Result<Shard, Failure> {
        Self::parse(text, &|name| std::env::var(name).ok())
    }

    /// As [`Shard::from_arg`], with the environment given (tests).
    pub fn parse(text: &str, env: &dyn Fn(&str) -> Option<String>) -> Result<Shard, Failure> {
        let t = text.trim();
        let (k, n) = match t.split_once('/') {
            Some((k, n)) => (k.trim(), Some(n.trim())),
            None => (t, None),
        };
        let count = match n {
            Some(n) => Some(n.parse::<usize>().ok().filter(|&n| n >= 1).ok_or_else(|| {
                usage(format!(
                    "--shard {t}: the number of shards `{n}` is not a whole number >= 1 ({EXAMPLES})"
                ))
            })?),
            None => None,
        };
        if k == "auto" {
            return from_scheduler(t, count, env);
        }
        let Some(count) = count else {
            return Err(usage(format!("--shard {t}: expected K/N ({EXAMPLES})")));
        };
        let index = k.parse::<usize>().ok().ok_or_else(|| {
            usage(format!(
                "--shard {t}: the shard `{k}` is not a whole number ({EXAMPLES})"
            ))
        })?;
        if !(1..=count).contains(&index) {
            return Err(usage(format!(
                "--shard {t}: shards are numbered 1 to {count} ({EXAMPLES})"
            )));
        }
        Ok(Shard { index, count })
    }

    /// The half-open range of item indices (0-based) of this shard of `len` items: the
    /// blocks of shards 1..N are contiguous, in order, and cover every item once.
    pub fn range(&self, len: usize) -> (usize, usize) {
        // u128: `len * count` cannot overflow.
        let at = |k: usize| ((k as u128 * len as u128) / self.count as u128) as usize;
        (at(self.index - 1), at(self.index))
    }

    /// `{"index", "count", "first", "last", "total", "job"}` (first and last 1-based,
    /// inclusive; an empty shard has `last = first - 1`). `job` describes what was split
    /// (the grid, the study's values, the settings), so that `qcar merge` can tell the
    /// shards of one job from those of another.
    pub fn json(&self, len: usize, job: String) -> serde_json::Value {
        let (first, last) = self.range(len);
        serde_json::json!({
            "index": self.index,
            "count": self.count,
            "first": first + 1,
            "last": last,
            "total": len,
            "job": job,
        })
    }
}

fn usage(message: String) -> Failure {
    Failure::Usage(message)
}

/// `auto` or `auto/N`: the shard of this array job, from Slurm's or Kubernetes's
/// environment.
fn from_scheduler(
    text: &str,
    count: Option<usize>,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<Shard, Failure> {
    let number = |name: &str| -> Result<Option<usize>, Failure> {
        match env(name) {
            None => Ok(None),
            Some(v) => v.trim().parse::<usize>().map(Some).map_err(|_| {
                usage(format!(
                    "--shard {text}: {name}={v} is not a whole number; give the shard as K/N"
                ))
            }),
        }
    };
    if let Some(id) = number("SLURM_ARRAY_TASK_ID")? {
        let min = number("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        let step = number("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
        let slurm_count = number("SLURM_ARRAY_TASK_COUNT")?;
        let count = match (count, slurm_count) {
            (Some(n), Some(s)) if n != s => {
                return Err(usage(format!(
                    "--shard {text}: this Slurm array has SLURM_ARRAY_TASK_COUNT={s} tasks, not {n}; write --shard auto to take Slurm's count"
                )));
            }
            (Some(n), _) => n,
            (None, Some(s)) => s,
            (None, None) => {
                return Err(usage(format!(
                    "--shard {text}: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not; write --shard auto/N"
                )));
            }
        };
        let offset = id.checked_sub(min).filter(|o| o % step == 0);
        let index = offset.map(|o| o / step + 1).filter(|&k| k <= count);
        return match index {
            Some(index) if count >= 1 => Ok(Shard { index, count }),
            _ => Err(usage(format!(
                "--shard {text}: Slurm task {id} is not one of {count} evenly spaced tasks from {min} (step {step}); \
                 for a list of task ids such as --array=1,3,7, give the shard as K/N"
            ))),
        };
    }
    if let Some(index0) = number("JOB_COMPLETION_INDEX")? {
        let Some(count) = count else {
            return Err(usage(format!(
                "--shard {text}: a Kubernetes indexed Job (JOB_COMPLETION_INDEX={index0}) does not tell its number of completions: write --shard auto/N with N = the Job's `completions`"
            )));
        };
        if index0 >= count {
            return Err(usage(format!(
                "--shard {text}: JOB_COMPLETION_INDEX={index0} is not below the {count} shards given"
            )));
        }
        return Ok(Shard {
            index: index0 + 1,
            count,
        });
    }
    Err(usage(format!(
        "--shard {text}: neither SLURM_ARRAY_TASK_ID (a Slurm array job) nor JOB_COMPLETION_INDEX (a Kubernetes indexed Job) is set; outside an array job give the shard as K/N"
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |name| {
            vars.iter()
                .find(|(k, _)| *k == name)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn shards_cover_every_item_once_in_order() {
        for len in [0, 1, 2, 7, 10, 1000] {
            for count in 1..=12 {
                let mut next = 0;
                for index in 1..=count {
                    let (a, b) = Shard { index, count }.range(len);
                    assert_eq!(a, next, "len {len}, {index}/{count}");
                    assert!(b >= a);
                    // Balanced: no block is more than one longer than another.
                    assert!(b - a <= len.div_ceil(count));
                    next = b;
                }
                assert_eq!(next, len);
            }
        }
    }

    #[test]
    fn explicit_shards() {
        let none = env(&[]);
        assert_eq!(
            Shard::parse("3/8", &none).ok(),
            Some(Shard { index: 3, count: 8 })
        );
        for bad in ["0/3", "4/3", "3", "a/3", "1/0", "1/-2", "/", ""] {
            assert!(Shard::parse(bad, &none).is_err(), "{bad}");
        }
    }

    #[test]
    fn slurm_arrays() {
        // --array=0-7
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
        ]);
        assert_eq!(
            Shard::parse("auto", &e).ok(),
            Some(Shard { index: 1, count: 8 })
        );
        // --array=1-8, the last task
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "8"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
        ]);
        assert_eq!(
            Shard::parse("auto", &e).ok(),
            Some(Shard { index: 8, count: 8 })
        );
        assert_eq!(
            Shard::parse("auto/8", &e).ok(),
            Some(Shard { index: 8, count: 8 })
        );
        assert!(Shard::parse("auto/9", &e).is_err());
        // --array=0-14:2 (8 tasks), task 6 is the fourth.
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "6"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
        ]);
        assert_eq!(
            Shard::parse("auto", &e).ok(),
            Some(Shard { index: 4, count: 8 })
        );
        // --array=1,3,7: task 7 is not on an even spacing.
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_STEP", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ]);
        assert!(Shard::parse("auto", &e).is_err());
    }

    #[test]
    fn kubernetes_indexed_jobs() {
        let e = env(&[("JOB_COMPLETION_INDEX", "0")]);
        assert_eq!(
            Shard::parse("auto/4", &e).ok(),
            Some(Shard { index: 1, count: 4 })
        );
        assert!(Shard::parse("auto", &e).is_err(), "the count is needed");
        let e = env(&[("JOB_COMPLETION_INDEX", "4")]);
        assert!(Shard::parse("auto/4", &e).is_err());
        assert!(Shard::parse("auto/4", &env(&[])).is_err(), "no scheduler");
        assert!(Shard::parse("auto", &env(&[("JOB_COMPLETION_INDEX", "x")])).is_err());
    }
}
