//! Tests of the generated protocol: wire round-trips, the descriptor set and
//! the rule that every element of the protocol carries a doc comment.

use std::collections::{BTreeSet, HashMap};

use l2e_proto::FILE_DESCRIPTOR_SET;
use l2e_proto::conv::{f32s_to_le_bytes, le_bytes_to_f32s};
use l2e_proto::v1::{
    Episode, InsertAck, InsertStatus, LatencyHistogram, Plan, PlanBatchResponse, PlanProblem,
    PlanResult, PushProblem, ReplayStatus, Role, SampleBatch, Scenario, Status, plan_problem,
    plan_result, status,
};
use prost::Message;
use prost_types::{DescriptorProto, FileDescriptorSet};

fn plan() -> Plan {
    Plan {
        length: 2,
        dim: 6,
        states: vec![
            0.0, 0.0, 0.14, 0.3, -0.2, 0.65, //
            0.1, 0.0, 0.14, 0.4, -0.2, 0.65,
        ],
        encoding: vec![0.3, -0.2, 1.0, -0.2],
        keyframes: vec![0.3, -0.2, 1.0, -0.2],
        id: Some(42),
    }
}

#[test]
fn episode_round_trips() {
    let episode = Episode {
        actor_id: "actor-3".into(),
        sequence: 17,
        scenario: Scenario::PushBasic as i32,
        plan: Some(plan()),
        steps: 2,
        obs_dim: 10,
        observations: (0..30).map(|i| i as f32 * 0.25).collect(),
        action_dim: 3,
        actions: vec![0.1, -0.1, 0.0, 0.05, 0.05, -0.05],
        goal_dim: 6,
        achieved_goals: (0..12).map(|i| -(i as f32)).collect(),
        weights_version: 1000,
        episode_return: 12.5,
        success: true,
        env_steps: 250_000,
        terminated: false,
        agent: 2,
    };
    episode.validate().unwrap();
    let bytes = episode.encode_to_vec();
    let back = Episode::decode(bytes.as_slice()).unwrap();
    assert_eq!(back, episode);
    assert_eq!(back.scenario(), Scenario::PushBasic);
    assert_eq!(back.plan.as_ref().and_then(|p| p.id), Some(42));

    // A corrupted buffer must not decode silently into the same episode.
    let truncated = &bytes[..bytes.len() - 3];
    assert!(Episode::decode(truncated).map_or(true, |e| e != episode));
}

#[test]
fn sample_batch_round_trips() {
    let (b, obs_dim, action_dim) = (4usize, 14usize, 3usize);
    let obs: Vec<f32> = (0..b * obs_dim).map(|i| i as f32 / 7.0).collect();
    let next_obs: Vec<f32> = obs.iter().map(|x| x + 1.0).collect();
    let action: Vec<f32> = (0..b * action_dim).map(|i| i as f32 * -0.01).collect();
    let reward = vec![1.0, 0.0, 0.25, 0.5];
    let done = vec![0.0, 0.0, 1.0, 0.0];
    let batch = SampleBatch {
        batch_size: b as u32,
        obs_dim: obs_dim as u32,
        action_dim: action_dim as u32,
        obs: f32s_to_le_bytes(&obs).into(),
        action: f32s_to_le_bytes(&action).into(),
        reward: f32s_to_le_bytes(&reward).into(),
        next_obs: f32s_to_le_bytes(&next_obs).into(),
        done: f32s_to_le_bytes(&done).into(),
        shard_id: 2,
        batch_index: 9,
        relabelled: 3,
        agent: 1,
    };
    batch.validate().unwrap();
    let back = SampleBatch::decode(batch.encode_to_vec().as_slice()).unwrap();
    assert_eq!(back, batch);
    assert_eq!(le_bytes_to_f32s(&back.obs).unwrap(), obs);
    assert_eq!(le_bytes_to_f32s(&back.next_obs).unwrap(), next_obs);
    assert_eq!(le_bytes_to_f32s(&back.action).unwrap(), action);
    assert_eq!(le_bytes_to_f32s(&back.reward).unwrap(), reward);
    assert_eq!(le_bytes_to_f32s(&back.done).unwrap(), done);
}

#[test]
fn oneofs_and_enums_round_trip() {
    let status = Status {
        role: Role::Replay as i32,
        version: "0.1.0".into(),
        uptime_seconds: 3.5,
        config_digest: "ab12".into(),
        counters: HashMap::from([("episodes".to_owned(), 4.0)]),
        labels: HashMap::from([("host".to_owned(), "local".to_owned())]),
        instance: "replay-1".into(),
        latency_histograms: HashMap::from([(
            "replay_relabel".to_owned(),
            LatencyHistogram {
                upper_bounds_seconds: vec![0.001, f64::INFINITY],
                cumulative_counts: vec![2, 3],
                count: 3,
                sum_seconds: 0.25,
            },
        )]),
        detail: Some(status::Detail::Replay(ReplayStatus {
            shard_id: 1,
            actor_episodes: HashMap::from([("actor-0".to_owned(), 4)]),
            ..Default::default()
        })),
    };
    let back = Status::decode(status.encode_to_vec().as_slice()).unwrap();
    assert_eq!(back, status);
    assert_eq!(back.role(), Role::Replay);

    let batch = PlanBatchResponse {
        results: vec![
            PlanResult {
                result: Some(plan_result::Result::Plan(plan())),
            },
            PlanResult {
                result: Some(plan_result::Result::Error("no path found".into())),
            },
        ],
    };
    assert_eq!(
        PlanBatchResponse::decode(batch.encode_to_vec().as_slice()).unwrap(),
        batch
    );

    let problem = PlanProblem {
        scenario: Scenario::PushObstacle as i32,
        problem: Some(plan_problem::Problem::Push(PushProblem {
            finger_z: 0.14,
            box_z: 0.65,
            goal_x: 1.0,
            ..Default::default()
        })),
        length: 100,
        intermediate_keyframes: 1,
        seed: u64::MAX,
    };
    assert_eq!(
        PlanProblem::decode(problem.encode_to_vec().as_slice()).unwrap(),
        problem
    );

    let ack = InsertAck {
        actor_id: "a".into(),
        sequence: 1,
        status: InsertStatus::Duplicate as i32,
        ..Default::default()
    };
    let back = InsertAck::decode(ack.encode_to_vec().as_slice()).unwrap();
    assert_eq!(back.status(), InsertStatus::Duplicate);
}

fn descriptor_set() -> FileDescriptorSet {
    FileDescriptorSet::decode(FILE_DESCRIPTOR_SET).expect("descriptor set decodes")
}

#[test]
fn descriptor_set_has_the_services() {
    let fds = descriptor_set();
    let mut services = BTreeSet::new();
    let mut methods = BTreeSet::new();
    for file in &fds.file {
        assert_eq!(file.package(), "l2e.v1", "{}", file.name());
        for service in &file.service {
            let name = format!("{}.{}", file.package(), service.name());
            for method in &service.method {
                methods.insert(format!("{name}/{}", method.name()));
            }
            services.insert(name);
        }
    }
    for expected in [
        "l2e.v1.Planner",
        "l2e.v1.Replay",
        "l2e.v1.Learner",
        "l2e.v1.Agent",
    ] {
        assert!(services.contains(expected), "{expected} in {services:?}");
    }
    for expected in [
        "l2e.v1.Planner/Plan",
        "l2e.v1.Planner/PlanBatch",
        "l2e.v1.Planner/Status",
        "l2e.v1.Replay/InsertEpisodes",
        "l2e.v1.Replay/Sample",
        "l2e.v1.Replay/Status",
        "l2e.v1.Learner/SubscribeWeights",
        "l2e.v1.Learner/GetLatestWeights",
        "l2e.v1.Learner/Status",
        "l2e.v1.Agent/Status",
    ] {
        assert!(methods.contains(expected), "{expected} in {methods:?}");
    }
    // The generated servers name the same services.
    use l2e_proto::v1::{
        agent_server::AgentServer, learner_server::LearnerServer, planner_server::PlannerServer,
        replay_server::ReplayServer,
    };
    use tonic::server::NamedService;
    for name in [
        <PlannerServer<()> as NamedService>::NAME,
        <ReplayServer<()> as NamedService>::NAME,
        <LearnerServer<()> as NamedService>::NAME,
        <AgentServer<()> as NamedService>::NAME,
    ] {
        assert!(services.contains(name), "{name} in {services:?}");
    }
}

/// One element of the protocol that must carry a leading doc comment.
struct Element {
    /// The SourceCodeInfo path of the element.
    path: Vec<i32>,
    /// A readable name for the failure message.
    name: String,
}

// Field numbers of descriptor.proto, as used in SourceCodeInfo paths.
const FILE_MESSAGE: i32 = 4;
const FILE_ENUM: i32 = 5;
const FILE_SERVICE: i32 = 6;
const MESSAGE_FIELD: i32 = 2;
const MESSAGE_NESTED: i32 = 3;
const MESSAGE_ENUM: i32 = 4;
const MESSAGE_ONEOF: i32 = 8;
const ENUM_VALUE: i32 = 2;
const SERVICE_METHOD: i32 = 2;

fn collect_enum(
    out: &mut Vec<Element>,
    path: Vec<i32>,
    scope: &str,
    e: &prost_types::EnumDescriptorProto,
) {
    let name = format!("{scope}.{}", e.name());
    for (i, value) in e.value.iter().enumerate() {
        let mut p = path.clone();
        p.extend([ENUM_VALUE, i as i32]);
        out.push(Element {
            path: p,
            name: format!("{name}.{}", value.name()),
        });
    }
    out.push(Element { path, name });
}

fn collect_message(out: &mut Vec<Element>, path: Vec<i32>, scope: &str, m: &DescriptorProto) {
    // Map entries are synthesised by the compiler and have no source.
    if m.options.as_ref().is_some_and(|o| o.map_entry()) {
        return;
    }
    let name = format!("{scope}.{}", m.name());
    for (i, field) in m.field.iter().enumerate() {
        let mut p = path.clone();
        p.extend([MESSAGE_FIELD, i as i32]);
        out.push(Element {
            path: p,
            name: format!("{name}.{}", field.name()),
        });
    }
    for (i, oneof) in m.oneof_decl.iter().enumerate() {
        // proto3 `optional` fields get a synthetic oneof with no source.
        let synthetic = m
            .field
            .iter()
            .any(|f| f.oneof_index == Some(i as i32) && f.proto3_optional());
        if !synthetic {
            let mut p = path.clone();
            p.extend([MESSAGE_ONEOF, i as i32]);
            out.push(Element {
                path: p,
                name: format!("{name}.{}", oneof.name()),
            });
        }
    }
    for (i, nested) in m.nested_type.iter().enumerate() {
        let mut p = path.clone();
        p.extend([MESSAGE_NESTED, i as i32]);
        collect_message(out, p, &name, nested);
    }
    for (i, e) in m.enum_type.iter().enumerate() {
        let mut p = path.clone();
        p.extend([MESSAGE_ENUM, i as i32]);
        collect_enum(out, p, &name, e);
    }
    out.push(Element { path, name });
}

/// Checks every message, field, oneof, enum, enum value, service and method
/// of the set for a non-empty leading comment; returns how many elements were
/// checked and the names of those without one.
fn missing_comments(fds: &FileDescriptorSet) -> (usize, Vec<String>) {
    let mut missing = Vec::new();
    let mut checked = 0;
    for file in &fds.file {
        let mut elements = Vec::new();
        let scope = file.package();
        for (i, m) in file.message_type.iter().enumerate() {
            collect_message(&mut elements, vec![FILE_MESSAGE, i as i32], scope, m);
        }
        for (i, e) in file.enum_type.iter().enumerate() {
            collect_enum(&mut elements, vec![FILE_ENUM, i as i32], scope, e);
        }
        for (i, s) in file.service.iter().enumerate() {
            let name = format!("{scope}.{}", s.name());
            for (j, method) in s.method.iter().enumerate() {
                elements.push(Element {
                    path: vec![FILE_SERVICE, i as i32, SERVICE_METHOD, j as i32],
                    name: format!("{name}/{}", method.name()),
                });
            }
            elements.push(Element {
                path: vec![FILE_SERVICE, i as i32],
                name,
            });
        }

        let comments: HashMap<&[i32], &str> = file
            .source_code_info
            .iter()
            .flat_map(|info| &info.location)
            .map(|l| (l.path.as_slice(), l.leading_comments()))
            .collect();
        for element in elements {
            checked += 1;
            let comment = comments.get(element.path.as_slice()).copied();
            if comment.is_none_or(|c| c.trim().is_empty()) {
                missing.push(element.name);
            }
        }
    }
    (checked, missing)
}

#[test]
fn every_element_has_a_doc_comment() {
    let fds = descriptor_set();
    for file in &fds.file {
        assert!(
            file.source_code_info.is_some(),
            "{} has no source info",
            file.name()
        );
    }
    let (checked, missing) = missing_comments(&fds);
    assert!(checked > 200, "only {checked} elements found");
    assert!(
        missing.is_empty(),
        "elements without a leading comment:\n{}",
        missing.join("\n")
    );
}

#[test]
fn doc_comment_check_detects_missing_comments() {
    // Drop the leading comments of one message, one field, one enum value and
    // one method from the real descriptor set: the check must name exactly
    // those.
    let mut fds = descriptor_set();
    let file = fds
        .file
        .iter_mut()
        .find(|f| f.name() == "l2e/v1/replay.proto")
        .expect("replay.proto in the set");
    let episode = file
        .message_type
        .iter()
        .position(|m| m.name() == "Episode")
        .expect("Episode in replay.proto") as i32;
    let drop = [
        vec![FILE_MESSAGE, episode],
        vec![FILE_MESSAGE, episode, MESSAGE_FIELD, 0],
        vec![FILE_ENUM, 0, ENUM_VALUE, 1],
        vec![FILE_SERVICE, 0, SERVICE_METHOD, 1],
    ];
    let info = file.source_code_info.as_mut().expect("source info");
    for path in &drop {
        let location = info
            .location
            .iter_mut()
            .find(|l| &l.path == path)
            .unwrap_or_else(|| panic!("a location for {path:?}"));
        location.leading_comments = Some("  \n".into());
    }
    let (_, mut missing) = missing_comments(&fds);
    missing.sort();
    assert_eq!(
        missing,
        [
            "l2e.v1.Episode",
            "l2e.v1.Episode.actor_id",
            "l2e.v1.InsertStatus.INSERT_STATUS_STORED",
            "l2e.v1.Replay/Sample",
        ]
    );
}

#[test]
fn reflection_accepts_the_descriptor_set() {
    tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(FILE_DESCRIPTOR_SET)
        .build_v1()
        .expect("reflection service builds from the descriptor set");
}
