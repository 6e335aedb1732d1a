//! Which Type-II windows the offline planners see (`--forecast`).

use crate::UserError;
use fortune_forecast::ForecasterKind;
use fortune_forecast::choice::{ChoiceError, has_histories};
use fortune_forecast::scenario::PoiWindows;
use fortune_model::{Scenario, Task};
use fortune_plan::{Method, Problem, ProblemError};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum PlanningError {
    #[error(
        "--forecast {0} needs observation histories on every Type-II PoI; this scenario has none \
         (use --forecast oracle, or a city/basel scenario)"
    )]
    NoHistories(ForecasterKind),
    #[error("{0}")]
    Forecaster(ChoiceError),
    #[error("forecast failed: {0}")]
    Forecast(fortune_forecast::ForecastError),
    #[error("{0}")]
    Problem(ProblemError),
}

impl UserError for PlanningError {
    fn is_bad_input(&self) -> bool {
        true
    }
}

/// The forecast Type-II windows to plan on (`None`: the true windows) and
/// the name of what produced them: the chosen forecaster, by default the
/// Transformer when every Type-II PoI carries observations, else the true
/// windows.
pub fn planning_windows(
    sc: &Scenario,
    choice: Option<ForecasterKind>,
    models: Option<&Path>,
) -> Result<(Option<Vec<PoiWindows>>, String), PlanningError> {
    let choice = choice.unwrap_or_else(|| ForecasterKind::default_for(sc));
    if choice != ForecasterKind::Oracle && !has_histories(sc) {
        return Err(PlanningError::NoHistories(choice));
    }
    let Some(f) = choice
        .forecaster(models)
        .map_err(PlanningError::Forecaster)?
    else {
        return Ok((None, ForecasterKind::Oracle.name().into()));
    };
    let windows =
        fortune_forecast::forecast_windows(sc, f.as_ref()).map_err(PlanningError::Forecast)?;
    Ok((Some(windows), choice.name().into()))
}

/// The planning tasks of [`planning_windows`] and what produced them.
pub fn planning_tasks(
    sc: &Scenario,
    choice: Option<ForecasterKind>,
    models: Option<&Path>,
) -> Result<(Vec<Task>, String), PlanningError> {
    let (windows, from) = planning_windows(sc, choice, models)?;
    let tasks = match windows {
        Some(w) => sc.tasks_with_windows(&w),
        None => sc.offline_tasks(),
    };
    Ok((tasks, from))
}

/// The problem the offline planners see (forecast windows where the
/// scenario carries observation histories and a forecaster was chosen, else
/// the true windows) and, only when that differs, the one on the true
/// windows: PureOn knows nothing in advance and reacts to the real
/// activations.
pub struct Problems {
    pub planners: Problem,
    truth: Option<Problem>,
}

impl Problems {
    pub fn new(sc: &Scenario, choice: Option<ForecasterKind>) -> Result<Self, PlanningError> {
        let truth_tasks = sc.offline_tasks();
        let tasks = match choice {
            Some(c) if has_histories(sc) => planning_tasks(sc, Some(c), None)?.0,
            _ => truth_tasks.clone(),
        };
        let truth = (tasks != truth_tasks)
            .then(|| Problem::new(sc, truth_tasks))
            .transpose()
            .map_err(PlanningError::Problem)?;
        let planners = Problem::new(sc, tasks).map_err(PlanningError::Problem)?;
        Ok(Self { planners, truth })
    }

    pub fn for_method(&self, method: Method) -> &Problem {
        match &self.truth {
            Some(t) if !method.sees_forecast() => t,
            _ => &self.planners,
        }
    }
}
