use std::path::{Path, PathBuf};
use std::process::Command;

use clap::Parser;
use serde_json::Value;

use super::*;

/// Parses `sweep` arguments as the command line would.
fn args(extra: &[&str]) -> SweepArgs {
    #[derive(clap::Parser)]
    struct Wrapper {
        #[command(flatten)]
        args: SweepArgs,
    }
    let mut full = vec!["sweep"];
    full.extend_from_slice(extra);
    Wrapper::parse_from(full).args
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("resq_sweep_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn no_env(_: &str) -> Option<String> {
    None
}

/// The quick sweep in this process, all trials: its merged outputs.
fn one_process(out: &Path) -> (Vec<Value>, Value) {
    let a = args(&[
        "--quick",
        "--quiet",
        "--threads",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    execute_with_env(&a, &no_env).expect("one-process sweep");
    results(out)
}

fn results(out: &Path) -> (Vec<Value>, Value) {
    crate::capacity::comparable(out).unwrap()
}

/// Environment variable that turns [`shard_worker`] into a sweep process: the sweep's
/// arguments separated by spaces.
const WORKER_ARGS: &str = "RESQ_SWEEP_WORKER_ARGS";

/// Starts this test binary as a separate sweep process (through [`shard_worker`]).
fn spawn_worker(sweep_args: &str, env: &[(&str, &str)]) -> std::process::Child {
    let mut cmd = Command::new(std::env::current_exe().unwrap());
    cmd.args([
        "--exact",
        "sweep::tests::shard_worker",
        "--ignored",
        "--quiet",
    ])
    .env(WORKER_ARGS, sweep_args)
    .env_remove("SLURM_ARRAY_TASK_ID")
    .env_remove("JOB_COMPLETION_INDEX")
    .stdout(std::process::Stdio::null());
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.spawn().unwrap()
}

/// Not a test on its own: the child process of the shard tests. Without
/// `RESQ_SWEEP_WORKER_ARGS` it does nothing.
#[test]
#[ignore = "helper process of the shard tests, started by them"]
fn shard_worker() {
    if let Ok(line) = std::env::var(WORKER_ARGS) {
        let words: Vec<&str> = line.split(' ').collect();
        execute(&args(&words)).expect("worker sweep");
    }
}

#[test]
fn three_shard_processes_merge_to_the_one_process_result() {
    let single = temp_dir("single");
    let sharded = temp_dir("sharded");
    let expected = one_process(&single);
    let out = sharded.to_str().unwrap();
    let common = format!("--quick --quiet --threads 1 --out {out}");
    // One shard per way of choosing it: the flag, a Slurm array task, a Kubernetes
    // Indexed Job pod; all three at once, as a scheduler runs them.
    let mut children = [
        spawn_worker(&format!("{common} --shard 0/3"), &[]),
        spawn_worker(
            &common,
            &[
                ("SLURM_ARRAY_TASK_ID", "1"),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
                ("SLURM_ARRAY_TASK_MIN", "0"),
            ],
        ),
        spawn_worker(
            &format!("{common} --shards 3"),
            &[("JOB_COMPLETION_INDEX", "2")],
        ),
    ];
    for c in &mut children {
        assert!(c.wait().unwrap().success());
    }
    let sweep = Sweep::from_args(&args(&["--quick"])).unwrap();
    let total = sweep.trials().len();
    for i in 0..3 {
        let lines = std::fs::read_to_string(sharded.join(format!("trials-{i}.jsonl"))).unwrap();
        let n = lines.lines().count();
        assert_eq!(
            n,
            (total + 2 - i) / 3,
            "shard {i} holds its own trials only"
        );
        for l in lines.lines() {
            let v: Value = serde_json::from_str(l).unwrap();
            assert_eq!(v["trial"].as_u64().unwrap() as usize % 3, i);
        }
    }
    assert!(!merged_path(&sharded).exists(), "a shard does not merge");
    // Rerun with another number of shards: every trial is found in some shard file.
    let report = execute_with_env(
        &args(&["--quick", "--quiet", "--shard", "1/2", "--out", out]),
        &no_env,
    )
    .unwrap();
    assert!(report.contains("0 trials run"), "{report}");
    crate::capacity::merge(&sharded, false).unwrap();
    let got = results(&sharded);
    assert_eq!(got.0.len(), total);
    assert_eq!(got, expected);
    let same_as = |other: &Path| MergeArgs {
        out: sharded.clone(),
        same_as: Some(other.to_path_buf()),
        allow_incomplete: false,
    };
    assert!(crate::capacity::merge_command(&same_as(&single)).is_ok());
    // And the check can fail: one trial's result changed in the reference.
    let trials = std::fs::read_to_string(merged_path(&single)).unwrap();
    let mut lines: Vec<Value> = trials
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    lines[3]["episodes"] = serde_json::json!(1);
    let text: String = lines.iter().map(|v| format!("{v}\n")).collect();
    std::fs::write(merged_path(&single), text).unwrap();
    let err = crate::capacity::merge_command(&same_as(&single)).unwrap_err();
    assert!(err.contains("differs") && err.contains("line 4"), "{err}");
    let _ = std::fs::remove_dir_all(&single);
    let _ = std::fs::remove_dir_all(&sharded);
}

#[test]
fn truncated_and_killed_shards_resume_to_the_same_result() {
    let reference = temp_dir("reference");
    let expected = one_process(&reference);
    let full = std::fs::read_to_string(reference.join("trials-0.jsonl")).unwrap();
    let lines: Vec<&str> = full.lines().collect();

    // A file cut in the middle of its 6th line, as a kill during a write leaves it.
    let cut = temp_dir("cut");
    std::fs::create_dir_all(&cut).unwrap();
    std::fs::copy(reference.join("sweep.json"), cut.join("sweep.json")).unwrap();
    let mut text: String = lines[..5].iter().map(|l| format!("{l}\n")).collect();
    text.push_str(&lines[5][..lines[5].len() / 2]);
    std::fs::write(cut.join("trials-0.jsonl"), &text).unwrap();
    let err = crate::capacity::merge(&cut, false).unwrap_err();
    assert!(err.contains("line 6 is truncated"), "{err}");
    let (done, note) = store::load_and_repair(
        &cut.join("trials-0.jsonl"),
        expected.1["sweep"].as_str().unwrap(),
    )
    .unwrap();
    assert_eq!(done.len(), 5);
    assert!(note.unwrap().contains("line 6 was cut off"));
    let report = execute_with_env(
        &args(&["--quick", "--quiet", "--out", cut.to_str().unwrap()]),
        &no_env,
    )
    .unwrap();
    assert!(
        report.contains(&format!(
            "{} trials run, 5 already recorded",
            lines.len() - 5
        )),
        "{report}"
    );
    assert_eq!(results(&cut), expected);

    // A real kill: a worker process stopped once it has recorded two trials.
    let killed = temp_dir("killed");
    let mut child = spawn_worker(
        &format!(
            "--quick --quiet --threads 1 --out {}",
            killed.to_str().unwrap()
        ),
        &[],
    );
    let file = killed.join("trials-0.jsonl");
    let started = std::time::Instant::now();
    while std::fs::read_to_string(&file).map_or(0, |t| t.lines().count()) < 2
        && started.elapsed().as_secs() < 60
    {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let recorded = std::fs::read_to_string(&file).unwrap().lines().count();
    assert!(
        recorded >= 2 && recorded < lines.len(),
        "killed after {recorded} trials"
    );
    execute_with_env(
        &args(&["--quick", "--quiet", "--out", killed.to_str().unwrap()]),
        &no_env,
    )
    .unwrap();
    assert_eq!(results(&killed), expected);
    for d in [reference, cut, killed] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn merge_rejects_missing_foreign_and_conflicting_trials() {
    let out = temp_dir("merge_checks");
    one_process(&out);
    let path = out.join("trials-0.jsonl");
    let full = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = full.lines().collect();
    // Missing: drop the first trial.
    std::fs::write(&path, lines[1..].join("\n") + "\n").unwrap();
    let err = crate::capacity::merge(&out, false).unwrap_err();
    assert!(err.contains("1 of 12 trials are missing"), "{err}");
    // As a progress report, the rest merges and capacity.json names the missing trial.
    crate::capacity::merge(&out, true).unwrap();
    let partial: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("capacity.json")).unwrap()).unwrap();
    assert_eq!(partial["complete"], false);
    assert_eq!(partial["missing_trials"], serde_json::json!([0]));
    assert_eq!(
        std::fs::read_to_string(merged_path(&out))
            .unwrap()
            .lines()
            .count(),
        11
    );
    // Another sweep's line.
    let foreign = lines[0].replace(r#""sweep":""#, r#""sweep":"x"#);
    std::fs::write(&path, format!("{}\n{foreign}\n", lines[1..].join("\n"))).unwrap();
    let err = crate::capacity::merge(&out, false).unwrap_err();
    assert!(err.contains("another sweep definition"), "{err}");
    // The same trial twice with different results, in a second shard file.
    std::fs::write(&path, full.clone()).unwrap();
    let changed = lines[0].replace(r#""greedy_success":["#, r#""greedy_success":[0.5,"#);
    let changed: Value = serde_json::from_str(&changed).unwrap_or_else(|_| {
        let mut v: Value = serde_json::from_str(lines[0]).unwrap();
        v["greedy_success"][0] = serde_json::json!(0.123);
        v
    });
    std::fs::write(out.join("trials-7.jsonl"), format!("{changed}\n")).unwrap();
    let err = crate::capacity::merge(&out, false).unwrap_err();
    assert!(
        err.contains("recorded twice with different results"),
        "{err}"
    );
    std::fs::remove_file(out.join("trials-7.jsonl")).unwrap();
    // A rerun with another definition in the same directory is refused.
    let err = execute_with_env(
        &args(&[
            "--quick",
            "--quiet",
            "--seeds",
            "3",
            "--out",
            out.to_str().unwrap(),
        ]),
        &no_env,
    )
    .unwrap_err();
    assert!(err.contains("defines another sweep"), "{err}");
    assert!(crate::capacity::merge(&out, false).is_ok());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn shard_selection_from_the_flag_slurm_and_kubernetes() {
    let env = |vars: &'static [(&'static str, &'static str)]| {
        move |name: &str| vars.iter().find(|v| v.0 == name).map(|v| v.1.to_string())
    };
    let shard = |index, count| Ok(Some(Shard { index, count }));
    assert_eq!(resolve_shard(Some("2/5"), None, &no_env), shard(2, 5));
    assert_eq!(resolve_shard(None, None, &no_env), Ok(None));
    let slurm = env(&[
        ("SLURM_ARRAY_TASK_ID", "4"),
        ("SLURM_ARRAY_TASK_COUNT", "4"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
    ]);
    assert_eq!(resolve_shard(None, None, &slurm), shard(3, 4));
    // The flag wins over the scheduler's variables.
    assert_eq!(resolve_shard(Some("0/2"), None, &slurm), shard(0, 2));
    let k8s = env(&[("JOB_COMPLETION_INDEX", "1")]);
    assert_eq!(resolve_shard(None, Some(3), &k8s), shard(1, 3));
    for (flag, shards, vars) in [
        (Some("3/3"), None, env(&[])),
        (Some("1"), None, env(&[])),
        (Some("a/2"), None, env(&[])),
        (Some("0/0"), None, env(&[])),
        (None, None, env(&[("JOB_COMPLETION_INDEX", "1")])),
        (None, Some(3), env(&[])),
        (None, None, env(&[("SLURM_ARRAY_TASK_ID", "1")])),
        (
            None,
            None,
            env(&[
                ("SLURM_ARRAY_TASK_ID", "5"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ]),
        ),
    ] {
        assert!(
            resolve_shard(flag, shards, &vars).is_err(),
            "{flag:?} {shards:?}"
        );
    }
}

#[test]
fn trial_streams_differ_across_sizes_routes_and_conditions() {
    let sweep = Sweep::from_args(&args(&[])).unwrap();
    let trials = sweep.trials();
    // 6 sizes × 4 K × 5 seeds of esn, and the memoryless floor at 4 K × 5 seeds.
    assert_eq!(trials.len(), 6 * 4 * 5 + 4 * 5);
    let mut seeds: Vec<u64> = trials.iter().map(|t| sweep.stream_seed(t)).collect();
    seeds.sort_unstable();
    seeds.dedup();
    assert_eq!(seeds.len(), trials.len());
    // Same seed number, different sizes: reservoirs whose first biases differ (one shared
    // seed would draw the same leading biases at every size).
    let bias = |t: &Trial| {
        let spec = sweep.spec(t).unwrap();
        let r = spec
            .agent
            .reservoir
            .build(&mut resq::seeded_rng(spec.agent.seed))
            .unwrap();
        r.bias()[..25].to_vec()
    };
    let by_size: Vec<Vec<f64>> = [25, 400, 800]
        .iter()
        .map(|&u| bias(trials.iter().find(|t| t.units == u && t.seed == 0).unwrap()))
        .collect();
    assert_ne!(by_size[0], by_size[1]);
    assert_ne!(by_size[1], by_size[2]);
    // The connectivity rule: mean in-degree 40, dense below 40 units.
    let density = |u: usize| {
        sweep
            .spec(trials.iter().find(|t| t.units == u).unwrap())
            .unwrap()
            .agent
            .reservoir
            .density
    };
    assert_eq!(density(25), 1.0);
    assert_eq!(density(400), 0.1);
    assert_eq!(density(800), 0.05);
    // The budget: 330 000 decisions for K = 2, × K / 2 in whole bins, ε stretched.
    assert_eq!(sweep.decisions(2), 330_000);
    assert_eq!(sweep.decisions(3), 496_000);
    assert_eq!(sweep.decisions(6), 990_000);
    let k6 = sweep
        .spec(trials.iter().find(|t| t.routes == 6).unwrap())
        .unwrap();
    assert_eq!(k6.agent.epsilon.switches().last(), Some(&990_000));
    assert_eq!(k6.eval_episodes, 600);
}

#[test]
fn sweep_bounds_are_errors_naming_the_flag() {
    for (bad, flag) in [
        (vec!["--units", "0"], "--units"),
        (vec!["--units", "100000"], "--units"),
        (vec!["--floor-units", "5000"], "--floor-units"),
        (vec!["--routes", "7"], "--routes"),
        (vec!["--routes", "1"], "--routes"),
        (vec!["--seeds", "0"], "--seeds"),
        (vec!["--seed", "18446744073709551615"], "--seed"),
        (vec!["--decisions-per-route", "0"], "--decisions-per-route"),
        (
            vec!["--decisions-per-route", "18446744073709551615"],
            "--decisions-per-route",
        ),
        (
            vec!["--eval-per-route", "1000000000000"],
            "--eval-per-route",
        ),
        (vec!["--seeds", "1000000000"], "trials"),
        (vec!["--threads", "100000"], "--threads"),
        (vec!["--shard", "4/4"], "--shard"),
    ] {
        let mut full = bad.clone();
        full.extend(["--quiet", "--out", "/nonexistent/never/written"]);
        let err = execute_with_env(&args(&full), &no_env).unwrap_err();
        assert!(err.contains(flag), "{bad:?}: {err}");
    }
}
