//! `l2e plan`: plan a JSON array of problems in-process (`--local`) or with a running planner (`--endpoint`).

use crate::input::{InputError, read_json};
use anyhow::Context;
use l2e_core::config::RunConfig;
use l2e_planning::problem::Task;
use l2e_planning::{DEFAULT_MAX_PLAN_LEN, PlanDefaults};
use l2e_proto::v1 as pb;
use std::path::{Path, PathBuf};

/// Flags of `l2e plan`.
#[derive(clap::Args)]
pub struct PlanArgs {
    /// Input JSON file (an array of problems), or `-` for stdin.
    #[arg(long, default_value = "-")]
    input: PathBuf,
    /// Plan in this process.
    #[arg(long, conflicts_with = "endpoint")]
    local: bool,
    /// Ask the planner at this address (host:port or http://host:port).
    #[arg(long, required_unless_present = "local")]
    endpoint: Option<String>,
    /// Run configuration whose plan settings (encoding, defaults) apply with `--local`.
    #[arg(long)]
    config: Option<PathBuf>,
}

/// One problem as users write it.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ProblemJson {
    scenario: String,
    /// Pushing: finger (x, y) or (x, y, relative z; default 0.14).
    finger: Option<Vec<f32>>,
    /// Pushing: box (x, y).
    #[serde(rename = "box")]
    box_xy: Option<Vec<f32>>,
    /// Maze: start (x, y).
    start: Option<Vec<f32>>,
    /// Goal (x, y): the box's for pushing, the position for the maze.
    goal: Vec<f32>,
    /// Maze obstacles as [x0, y0, x1, y1].
    #[serde(default)]
    obstacles: Vec<[f32; 4]>,
    /// Plan length L (default: the scenario's).
    length: Option<u32>,
    /// Intermediate box keyframes (pushing; 0 or absent: the scenario's default).
    keyframes: Option<u32>,
    #[serde(default)]
    seed: u64,
}

/// One plan as printed.
#[derive(serde::Serialize)]
struct PlanJson {
    plan: Vec<Vec<f32>>,
    encoding: Vec<f32>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    keyframes: Vec<[f32; 2]>,
}

/// The outcome of `l2e plan`: input problems are exit code 2, planner trouble exit code 1.
pub enum PlanFailure {
    /// Malformed input (names the field).
    Input(InputError),
    /// The planner could not be reached or failed.
    Other(anyhow::Error),
}

impl From<InputError> for PlanFailure {
    fn from(e: InputError) -> Self {
        PlanFailure::Input(e)
    }
}

/// Runs the command and returns the JSON array to print.
pub fn run(args: &PlanArgs) -> Result<serde_json::Value, PlanFailure> {
    let problems: Vec<ProblemJson> = read_json(&args.input)?;
    let protos = problems
        .iter()
        .enumerate()
        .map(|(i, p)| to_proto(p).map_err(|e| prefix(e, i)))
        .collect::<Result<Vec<_>, _>>()?;
    let results = if args.local {
        plan_local(&protos, args.config.as_deref())?
    } else {
        let endpoint = args.endpoint.as_deref().expect("clap requires it");
        plan_remote(endpoint, protos)?
    };
    Ok(serde_json::Value::Array(results))
}

fn plan_local(
    problems: &[pb::PlanProblem],
    config: Option<&Path>,
) -> Result<Vec<serde_json::Value>, PlanFailure> {
    let run = match config {
        Some(path) => RunConfig::load(path).map_err(|e| PlanFailure::Input(e.into()))?,
        None => RunConfig::default_for(l2e_core::Scenario::PushBasic),
    };
    let config = PlanDefaults {
        run: &run,
        max_plan_len: DEFAULT_MAX_PLAN_LEN,
    };
    let mut out = Vec::with_capacity(problems.len());
    for (i, p) in problems.iter().enumerate() {
        let task = Task::from_proto(p, &config).map_err(|e| {
            PlanFailure::Input(InputError::Invalid(l2e_core::Error::invalid(
                format!("[{i}]"),
                e.to_string(),
            )))
        })?;
        match task.solve(&config) {
            Ok(plan) => out.push(plan_json(&plan)),
            Err(e) => out.push(serde_json::json!({ "error": e.to_string() })),
        }
    }
    Ok(out)
}

fn plan_remote(
    endpoint: &str,
    problems: Vec<pb::PlanProblem>,
) -> Result<Vec<serde_json::Value>, PlanFailure> {
    let url = l2e_runtime::serve::endpoint_url(endpoint);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| PlanFailure::Other(e.into()))?;
    rt.block_on(async move {
        let mut client = pb::planner_client::PlannerClient::connect(url.clone())
            .await
            .with_context(|| format!("cannot connect to the planner at {url}"))
            .map_err(PlanFailure::Other)?;
        let mut request = tonic::Request::new(pb::PlanBatchRequest { problems });
        request.set_timeout(std::time::Duration::from_secs(60));
        let response = client.plan_batch(request).await.map_err(|s| {
            if s.code() == tonic::Code::InvalidArgument {
                PlanFailure::Input(InputError::Invalid(l2e_core::Error::invalid(
                    "problems",
                    s.message().to_owned(),
                )))
            } else {
                PlanFailure::Other(anyhow::anyhow!(
                    "planner answered {:?}: {}",
                    s.code(),
                    s.message()
                ))
            }
        })?;
        Ok(response
            .into_inner()
            .results
            .iter()
            .map(|r| match &r.result {
                Some(pb::plan_result::Result::Plan(p)) => plan_json(p),
                Some(pb::plan_result::Result::Error(e)) => serde_json::json!({ "error": e }),
                None => serde_json::json!({ "error": "the planner returned an empty result" }),
            })
            .collect())
    })
}

fn plan_json(p: &pb::Plan) -> serde_json::Value {
    let dim = (p.dim as usize).max(1);
    serde_json::to_value(PlanJson {
        plan: p.states.chunks(dim).map(<[f32]>::to_vec).collect(),
        encoding: p.encoding.clone(),
        keyframes: p.keyframes.chunks_exact(2).map(|k| [k[0], k[1]]).collect(),
    })
    .expect("plans serialise")
}

fn prefix(e: l2e_core::Error, i: usize) -> InputError {
    match e {
        l2e_core::Error::Invalid { field, reason } => {
            InputError::Invalid(l2e_core::Error::Invalid {
                field: format!("[{i}].{field}"),
                reason,
            })
        }
        other => InputError::Invalid(other),
    }
}

fn pair(field: &str, v: &Option<Vec<f32>>) -> Result<[f32; 2], l2e_core::Error> {
    match v.as_deref() {
        Some([x, y]) => Ok([*x, *y]),
        Some(other) => Err(l2e_core::Error::invalid(
            field,
            format!("expected [x, y], got {} numbers", other.len()),
        )),
        None => Err(l2e_core::Error::invalid(field, "missing")),
    }
}

fn to_proto(p: &ProblemJson) -> Result<pb::PlanProblem, l2e_core::Error> {
    let scenario: l2e_core::Scenario = p
        .scenario
        .parse()
        .map_err(|e: l2e_core::Error| l2e_core::Error::invalid("scenario", e.to_string()))?;
    let goal = pair("goal", &Some(p.goal.clone()))?;
    let problem = if scenario.is_push() {
        let finger = match p.finger.as_deref() {
            Some([x, y]) => [*x, *y, l2e_core::geometry::FINGER_Z_NOMINAL],
            Some([x, y, z]) => [*x, *y, *z],
            Some(other) => {
                return Err(l2e_core::Error::invalid(
                    "finger",
                    format!("expected [x, y] or [x, y, z], got {} numbers", other.len()),
                ));
            }
            None => return Err(l2e_core::Error::invalid("finger", "missing")),
        };
        let b = pair("box", &p.box_xy)?;
        pb::plan_problem::Problem::Push(pb::PushProblem {
            finger_x: finger[0],
            finger_y: finger[1],
            finger_z: finger[2],
            box_x: b[0],
            box_y: b[1],
            box_z: l2e_core::geometry::BOX_REST_Z,
            goal_x: goal[0],
            goal_y: goal[1],
        })
    } else {
        let s = pair("start", &p.start)?;
        pb::plan_problem::Problem::Maze(pb::MazeProblem {
            start_x: s[0],
            start_y: s[1],
            goal_x: goal[0],
            goal_y: goal[1],
            obstacles: p
                .obstacles
                .iter()
                .map(|r| pb::Rect {
                    x0: r[0],
                    y0: r[1],
                    x1: r[2],
                    y1: r[3],
                })
                .collect(),
        })
    };
    Ok(pb::PlanProblem {
        scenario: pb::Scenario::from(scenario) as i32,
        problem: Some(problem),
        length: p.length.unwrap_or(0),
        intermediate_keyframes: p.keyframes.unwrap_or(0),
        seed: p.seed,
    })
}
