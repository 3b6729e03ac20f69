//! Step-wise orchestration: one subcommand per stage RPC, and `pipeline` for
//! RunPipeline on a resident mesh. Each prints the stage's result on stdout.

use polycube_api::pb::{self, Stage};
use serde_json::{Value, json};

use crate::connect::Client;
use crate::exit::{Failure, USAGE};
use crate::progress::Bars;

/// Parses `KEY=VALUE` parameters.
pub fn params(pairs: &[String]) -> anyhow::Result<pb::StageParams> {
    let mut values = std::collections::BTreeMap::new();
    for p in pairs {
        let (k, v) = p
            .split_once('=')
            .ok_or_else(|| Failure::new(USAGE, format!("--param {p:?}: expected KEY=VALUE")))?;
        values.insert(k.to_string(), v.to_string());
    }
    Ok(pb::StageParams { values })
}

/// Parses a stage name ("cut", "quaternion_field", ...; `-` works for `_`).
pub fn stage(name: &str) -> anyhow::Result<Stage> {
    Stage::from_name(&name.replace('-', "_")).ok_or_else(|| {
        let known: Vec<&str> = Stage::PIPELINE.iter().map(|k| k.name()).collect();
        Failure::new(
            USAGE,
            format!("unknown stage {name:?} (stages: {})", known.join(", ")),
        )
        .into()
    })
}

/// A stage result as JSON.
pub fn result_json(r: &pb::StageResult) -> Value {
    json!({
        "mesh_id": r.mesh_id,
        "stage": Stage::name_of(r.stage),
        "implementation": r.implementation,
        "seconds": r.seconds,
        "report": serde_json::from_str::<Value>(&r.report_json).unwrap_or(Value::Null),
    })
}

/// Runs one stage RPC and prints its result.
pub async fn run_one(
    client: &mut Client,
    kind: Stage,
    step: bool,
    req: pb::StageRequest,
) -> anyhow::Result<()> {
    let result = match kind {
        Stage::Unspecified => anyhow::bail!("no stage given"),
        Stage::Tetrahedralize => client.tetrahedralize(req).await?.into_inner(),
        Stage::Cut => client.cut(req).await?.into_inner(),
        Stage::QuaternionField => client.solve_quaternion_field(req).await?.into_inner(),
        Stage::Rounding if step => client.rounding_step(req).await?.into_inner(),
        Stage::Rounding => run_rounding(client, req).await?,
        Stage::HardAlign => client.hard_align(req).await?.into_inner(),
        Stage::Quantize => client.quantize(req).await?.into_inner(),
        Stage::Repair => client.repair_injectivity(req).await?.into_inner(),
        Stage::ExtractHex => client.extract_hex(req).await?.into_inner(),
        Stage::ImproveHex => client.improve_hex(req).await?.into_inner(),
    };
    println!("{:#}", result_json(&result));
    Ok(())
}

async fn run_rounding(
    client: &mut Client,
    req: pb::StageRequest,
) -> anyhow::Result<pb::StageResult> {
    let bars = Bars::new(1);
    bars.started(pb::Stage::Rounding as i32, &req.implementation);
    let mut stream = client.run_rounding(req).await?.into_inner();
    let mut result = None;
    while let Some(event) = stream.message().await? {
        match event.event {
            Some(pb::stage_event::Event::Progress(p)) => bars.progress(&p),
            Some(pb::stage_event::Event::Result(r)) => {
                bars.done(&r);
                result = Some(r);
            }
            None => {}
        }
    }
    bars.finish();
    result.ok_or_else(|| anyhow::anyhow!("the rounding stream ended without a result"))
}

/// Per-stage choices from `--use STAGE=IMPL` and `--param STAGE.KEY=VALUE`.
pub fn choices(uses: &[String], params: &[String]) -> anyhow::Result<Vec<pb::StageChoice>> {
    fn slot(out: &mut Vec<pb::StageChoice>, kind: Stage) -> &mut pb::StageChoice {
        let stage = kind as i32;
        let i = match out.iter().position(|c| c.stage == stage) {
            Some(i) => i,
            None => {
                out.push(pb::StageChoice {
                    stage,
                    implementation: String::new(),
                    params: Some(Default::default()),
                });
                out.len() - 1
            }
        };
        &mut out[i]
    }
    let mut out = Vec::new();
    for u in uses {
        let (s, imp) = u.split_once('=').ok_or_else(|| {
            Failure::new(USAGE, format!("--use {u:?}: expected STAGE=IMPLEMENTATION"))
        })?;
        slot(&mut out, stage(s)?).implementation = imp.to_string();
    }
    for p in params {
        let bad = || Failure::new(USAGE, format!("--param {p:?}: expected STAGE.KEY=VALUE"));
        let (lhs, v) = p.split_once('=').ok_or_else(bad)?;
        let (s, k) = lhs.split_once('.').ok_or_else(bad)?;
        let choice = slot(&mut out, stage(s)?);
        choice
            .params
            .get_or_insert_with(Default::default)
            .values
            .insert(k.to_string(), v.to_string());
    }
    Ok(out)
}

/// The outcome of RunPipeline.
pub struct PipelineOutcome {
    /// The final event.
    pub done: pb::PipelineDone,
}

/// Runs RunPipeline with progress bars.
pub async fn run_pipeline(
    client: &mut Client,
    req: pb::RunPipelineRequest,
) -> anyhow::Result<PipelineOutcome> {
    let bars = Bars::new(Stage::range(req.first, req.last).len() as u64);
    let mut stream = match client.run_pipeline(req).await {
        Ok(s) => s.into_inner(),
        Err(e) => {
            bars.finish();
            return Err(e.into());
        }
    };
    let mut done = None;
    loop {
        let event = match stream.message().await {
            Ok(Some(e)) => e,
            Ok(None) => break,
            Err(e) => {
                bars.finish();
                return Err(e.into());
            }
        };
        match event.event {
            Some(pb::pipeline_event::Event::Started(c)) => bars.started(c.stage, &c.implementation),
            Some(pb::pipeline_event::Event::Progress(p)) => bars.progress(&p),
            Some(pb::pipeline_event::Event::StageDone(r)) => bars.done(&r),
            Some(pb::pipeline_event::Event::Done(d)) => done = Some(d),
            None => {}
        }
    }
    bars.finish();
    let done =
        done.ok_or_else(|| anyhow::anyhow!("the pipeline stream ended without its final event"))?;
    Ok(PipelineOutcome { done })
}

/// Prints the verdict of a finished pipeline as the last line of stdout;
/// an invalid one is an error with exit code 6, after the line.
pub fn print_verdict(done: &pb::PipelineDone) -> anyhow::Result<()> {
    let Some(v) = &done.verdict else {
        return Ok(());
    };
    println!("{}", v.line);
    if v.valid {
        Ok(())
    } else {
        Err(crate::exit::Failure::new(
            crate::exit::INVALID_RESULT,
            "the hex mesh is not valid (see the verdict above); the files are written",
        )
        .into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uses_and_params_group_by_stage() {
        let c = choices(
            &["rounding=extrinsic".into()],
            &["rounding.max_steps=3".into(), "cut.seed=1".into()],
        )
        .unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].stage, pb::Stage::Rounding as i32);
        assert_eq!(c[0].implementation, "extrinsic");
        assert_eq!(c[0].params.as_ref().unwrap().values["max_steps"], "3");
        assert_eq!(c[1].stage, pb::Stage::Cut as i32);
        assert!(choices(&["nonsense=x".into()], &[]).is_err());
        assert!(choices(&[], &["cut=1".into()]).is_err());
        assert_eq!(stage("quaternion-field").unwrap(), Stage::QuaternionField);
    }
}
