//! Array tasks map to shards by the declared split, whatever the array's numbering, and
//! never by the size of the array that happens to run.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use ismh_sweep::cluster::{shard_folder, ClusterDeclaration};
use ismh_sweep::slurm::{array_task, slurm_shard};
use ismh_sweep::{parse_set, SweepDefinition, SweepError, SweepPlan};

fn temp(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ismh-sweep-cluster-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn definition(seed: u64) -> SweepDefinition {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper_sim1_ismh.toml");
    let plan = SweepPlan::new(
        &[file],
        vec![parse_set("plant.k=90:110:10").unwrap()],
        Vec::new(),
        4,
        seed,
    )
    .unwrap();
    SweepDefinition::of(&plan).unwrap()
}

/// An environment of array-task variables: (id, count, min, max, step).
fn env(vars: (u64, u64, u64, u64, u64)) -> impl Fn(&str) -> Option<String> {
    let (id, count, min, max, step) = vars;
    let m: HashMap<&str, String> = [
        ("SLURM_JOB_ID", "77".to_string()),
        ("SLURM_ARRAY_TASK_ID", id.to_string()),
        ("SLURM_ARRAY_TASK_COUNT", count.to_string()),
        ("SLURM_ARRAY_TASK_MIN", min.to_string()),
        ("SLURM_ARRAY_TASK_MAX", max.to_string()),
        ("SLURM_ARRAY_TASK_STEP", step.to_string()),
    ]
    .into_iter()
    .collect();
    move |k| m.get(k).cloned()
}

#[test]
fn outside_an_array_is_refused_clearly() {
    let none = |_: &str| None;
    let e = array_task(&none).unwrap_err().to_string();
    assert!(
        e.contains("not inside a Slurm job") && e.contains("SLURM_ARRAY_TASK_ID"),
        "{e}"
    );
    let job = |k: &str| (k == "SLURM_JOB_ID").then(|| "12".to_string());
    let e = array_task(&job).unwrap_err().to_string();
    assert!(e.contains("Slurm job 12 is not an array job"), "{e}");
    let bad = |k: &str| (k == "SLURM_ARRAY_TASK_ID").then(|| "x1".to_string());
    assert!(array_task(&bad).unwrap_err().to_string().contains("x1"));
}

#[test]
fn zero_and_one_based_arrays_and_steps_map_every_task_to_its_own_shard() {
    let sweep = definition(1);
    // (array ids, step): 0-3, 1-4, 10-40:10.
    for (ids, step) in [
        (vec![0, 1, 2, 3], 1),
        (vec![1, 2, 3, 4], 1),
        (vec![10, 20, 30, 40], 10),
    ] {
        let root = temp(&format!("map{}-{step}", ids[0]));
        let (min, max) = (ids[0], ids[3]);
        let mut shards = Vec::new();
        for &id in &ids {
            let (shard, folder) =
                slurm_shard(&root, &sweep, &env((id, 4, min, max, step))).unwrap();
            assert_eq!(shard.count, 4);
            assert_eq!(folder, shard_folder(&root, shard.index));
            shards.push(shard.index);
        }
        assert_eq!(shards, [0, 1, 2, 3], "ids {ids:?}");
    }
}

#[test]
fn a_resubmitted_subset_keeps_the_declared_split() {
    let sweep = definition(1);
    let root = temp("resubmit");
    // The first submission (1-based, 8 tasks) declares the split …
    let (shard, _) = slurm_shard(&root, &sweep, &env((1, 8, 1, 8, 1))).unwrap();
    assert_eq!((shard.index, shard.count), (0, 8));
    // … a re-submission of tasks 4 and 7 alone (count 2, min 4, max 7) maps them to the
    // same shards as before, not to shards of 2.
    for (id, want) in [(4, 3), (7, 6)] {
        let (shard, folder) = slurm_shard(&root, &sweep, &env((id, 2, 4, 7, 3))).unwrap();
        assert_eq!((shard.index, shard.count), (want, 8), "task {id}");
        assert!(folder.ends_with(format!("shard-{want:04}")));
    }
    // A task id that is no shard of the split is refused, naming the split.
    let e = slurm_shard(&root, &sweep, &env((9, 1, 9, 9, 1))).unwrap_err();
    assert!(matches!(e, SweepError::Scheduler(_)));
    assert!(e.to_string().contains("8 shards: task ids 1 to 8"), "{e}");
    // Another sweep in the same folder is refused, saying what differs.
    let e = slurm_shard(&root, &definition(2), &env((2, 8, 1, 8, 1))).unwrap_err();
    assert!(e.to_string().contains("--seed 1, not 2"), "{e}");
}

#[test]
fn an_irregular_array_cannot_declare_a_split() {
    let sweep = definition(1);
    let root = temp("irregular");
    // --array=1,3,7: 3 tasks between 1 and 7.
    let e = slurm_shard(&root, &sweep, &env((3, 3, 1, 7, 1))).unwrap_err();
    assert!(e.to_string().contains("not a regular range"), "{e}");
    assert!(!root.join("cluster.json").exists());
}

#[test]
fn tasks_declaring_at_once_agree_on_one_declaration() {
    let sweep = definition(1);
    let root = temp("race");
    let decls: Vec<ClusterDeclaration> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..8u64)
            .map(|i| {
                let (root, sweep) = (&root, &sweep);
                s.spawn(move || {
                    // Each thread claims a different split; the first one wins for all.
                    ClusterDeclaration::new(sweep.clone(), 4 + i, 0, 1)
                        .unwrap()
                        .declare(root)
                        .unwrap()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let stored = ClusterDeclaration::read(&root).unwrap().unwrap();
    assert!(decls.iter().all(|d| *d == stored));
}
