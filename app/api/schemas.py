"""Public request and response shapes, kept apart from the table models.

Response shapes read table rows by attribute (`from_attributes`): routes return rows, and the
CLI's `--json` prints `Schema.model_validate(row).model_dump(mode="json")`, so the two cannot
differ."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal, get_args

from pydantic import (AfterValidator, AliasPath, BaseModel, ConfigDict, Field, PlainSerializer, StrictBool,
                      StringConstraints, model_validator)

from app.db.models import (EPISODE_STATUSES, JOB_KINDS, JOB_STATUSES, LABEL_SOURCES, PROTOCOLS, ROLES, SPLITS, Dataset,
                           Job, as_utc)
from app.services.export import EXPORT_SPLITS, FORMATS
from vbt_core.data.mixing import check_mix
from vbt_core.study.plan import SCALES

MAX_ID = 2**31 - 1  # row ids are 32-bit in the store (app/api/deps.py)
# Names as the store allows them; a name in a path or a query is checked too (deps.py), so
# bytes PostgreSQL refuses in text (NUL) never reach a query.
USER_NAME = r"^[A-Za-z0-9._-]+$"
DATASET_NAME = r"^[A-Za-z0-9][A-Za-z0-9_.-]*$"

# Free text kept in the audit trail: trimmed, at most 255 characters, no NUL; a reason says
# something (a character other than white space).
Note = Annotated[str, StringConstraints(strip_whitespace=True, max_length=255, pattern=r"^[^\x00]*$")]
Reason = Annotated[str, StringConstraints(strip_whitespace=True, min_length=1, max_length=255,
                                          pattern=r"^[^\x00]*[^\s\x00][^\x00]*$")]

# The store's enumerations, as OpenAPI enums: their values are listed once, in app.db.models.
Role = Literal[*ROLES]
EpisodeStatus = Literal[*EPISODE_STATUSES]
Split = Literal[*SPLITS]
JobKind = Literal[*JOB_KINDS]
JobStatus = Literal[*JOB_STATUSES]
LabelSource = Literal[*LABEL_SOURCES]
Protocol = Literal[*PROTOCOLS]


# Every timestamp shown: ISO 8601 in UTC, with its offset ("+00:00").
UTCDatetime = Annotated[datetime, AfterValidator(as_utc), PlainSerializer(datetime.isoformat, when_used="json")]


class UserOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    name: str
    role: Role
    created_at: UTCDatetime
    active: bool = Field(description="false once the token is revoked, until a new one is rotated in")
    system: bool = Field(description="the product's own account (scripted operator, evaluator): no token")


class AuditOut(BaseModel):
    id: int
    at: UTCDatetime
    actor: str | None = Field(description="the admin or researcher who acted; null: the command line")
    action: str
    target: str = Field(description="what was acted on: a user's name, 'episode N', 'job N'")
    detail: dict[str, Any]


class UserToken(BaseModel):
    name: str
    token: str = Field(description="shown only now; the user's previous token no longer works")


def _admits(annotation: Any, kind: type) -> bool:
    return annotation is kind or any(_admits(arg, kind) for arg in get_args(annotation))


def _as_int(value: Any) -> Any:
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return [_as_int(v) for v in value] if isinstance(value, list) else value


class Body(BaseModel):
    """A request body, read as its schema says: unknown fields and loose types (false for 0,
    "3" for 3) are refused (strict mode), but 3.0 is an integer, as JSON Schema has it."""
    model_config = ConfigDict(extra="forbid", strict=True)

    @model_validator(mode="before")
    @classmethod
    def _integral_floats_are_integers(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        integers = {name for name, field in cls.model_fields.items()
                    if _admits(field.annotation, int) and not _admits(field.annotation, float)}
        return {name: _as_int(value) if name in integers else value for name, value in data.items()}


class UserCreate(Body):
    name: str = Field(min_length=1, max_length=64, pattern=USER_NAME)
    role: Role


class UserCreated(UserOut):
    token: str = Field(description="shown once; stored only as a hash")


class KeyEventOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    step: int
    kind: str


class FlagOut(BaseModel):
    """A quality flag (vbt_core/data/flags.py): what to look at, at which steps, and why."""
    model_config = ConfigDict(from_attributes=True)
    name: str
    start_step: int = Field(description="first step flagged")
    end_step: int = Field(description="last step flagged, inclusive")
    reason: str
    dismissed: bool = Field(description="a reviewer kept the episode and dismissed this flag")

    @model_validator(mode="before")
    @classmethod
    def _dismissed(cls, value):
        if hasattr(value, "dismissed_at"):
            return {k: getattr(value, k) for k in ("name", "start_step", "end_step", "reason")} | {
                "dismissed": value.dismissed_at is not None}
        return value


class EpisodeOut(BaseModel):
    """An episode (`GET /episodes`, `vbt episodes --json`)."""
    model_config = ConfigDict(from_attributes=True)
    id: int
    protocol: str
    operator: str = Field(validation_alias=AliasPath("operator", "name"))
    status: EpisodeStatus
    num_steps: int
    success: bool | None = Field(description="the simulator's ground truth")
    lift_fraction: float | None
    operator_success: bool | None = Field(description="what the operator said; null: not asked")
    seed: int
    started_at: UTCDatetime
    ended_at: UTCDatetime | None
    key_events: list[KeyEventOut]
    trashed_at: UTCDatetime | None = Field(description="when it went to the trash; null: not in it")
    trash_reason: str | None
    miss_mode: str | None = Field(description="how the scripted VBT operator missed on purpose "
                                  "(premature, near, far); null for every other episode")
    flags: list[FlagOut] = Field(description="its quality flags in step order (to an operator, none that "
                                             "reads the labelers' votes)")


class StepAction(BaseModel):
    dx: float
    dy: float
    dz: float
    gripper: float
    terminate: float


class EpisodeStep(BaseModel):
    index: int
    action: StepAction
    reward: float = Field(description="the simulator's reward as recorded (datasets recompute theirs from their label source)")
    phase: str
    terminal: bool
    lift_fraction: float = Field(description="of the shirt, after the step")
    gripper_closed: bool = Field(description="after the step")


class TrashIn(Body):
    reason: Reason = Field(description="why it goes to the trash (kept in the audit trail)")


class DismissIn(Body):
    note: Note = Field("", description="why the episode is kept (kept in the audit trail)")


class DatasetRequest(Body):
    """How to draw a dataset (`POST /datasets/preview` shows what it would hold)."""
    mix: dict[Protocol, Annotated[float, Field(gt=0, le=1)]] = Field(
        min_length=1, description="share of the steps per protocol, each in (0, 1], summing to 1")
    steps: int = Field(ge=1, le=10_000_000, description="steps in all, train and held-out")
    holdout: float = Field(0.0, ge=0.0, lt=1.0, description="share of each component's episodes held out")
    seed: int = Field(0, ge=0, le=2**31 - 1)
    label_source: LabelSource = "simulator"
    operator: str | None = Field(None, max_length=64, pattern=USER_NAME, description="only this user's episodes")

    @model_validator(mode="after")
    def _mix_sums_to_one(self) -> "DatasetRequest":
        check_mix(self.mix)
        return self


class DatasetCreate(DatasetRequest):
    name: str = Field(min_length=1, max_length=128, pattern=DATASET_NAME)


class PreviewProtocol(BaseModel):
    protocol: str
    share: float
    complete_episodes: int = Field(description="complete, out of the trash")
    labelled_episodes: int = Field(description="of those, with a label under the label source")
    usable_episodes: int = Field(description="of those, usable (Success and VBT: conforming successes only)")
    usable_steps: int
    needed_steps: int
    missing_steps: int = Field(description="steps to collect before the request can be met")


class PreviewDraw(BaseModel):
    train_episodes: int
    heldout_episodes: int
    train_steps: int
    heldout_steps: int
    steps_by_protocol: dict[str, int]


class DatasetPreview(BaseModel):
    protocols: list[PreviewProtocol]
    draw: PreviewDraw | None = Field(description="what would be drawn; null when the request cannot be met")
    problem: str | None = Field(description="why it cannot be met")


class GraspPoint(BaseModel):
    episode_id: int
    x: float = Field(description="metres along the shirt, in its own frame")
    y: float = Field(description="metres across it")


class KindRate(BaseModel):
    kind: str | int
    episodes: int
    successes: int
    success_rate: float


class ThinKind(BaseModel):
    fold: str
    distractors: int
    episodes: int


class Coverage(BaseModel):
    episodes: int
    grasps: dict[str, list[GraspPoint]] = Field(description="missed_grasp and successful_grasp points")
    shirt_outline: list[list[float]] = Field(description="the flat shirt's mesh vertices (x, y), same frame")
    folds: list[KindRate]
    distractors: list[KindRate]
    thinnest: list[ThinKind] = Field(description="the scene kinds (fold, distractor count) seen least")


class DatasetOut(BaseModel):
    """A dataset version and how it was drawn (`vbt dataset create|list --json`)."""
    model_config = ConfigDict(from_attributes=True)
    id: int
    name: str
    version: int
    label_source: LabelSource
    created_at: UTCDatetime
    mix: dict[str, float]
    steps: int
    holdout: float
    seed: int
    train_episodes: int
    heldout_episodes: int
    train_steps: int
    heldout_steps: int
    steps_by_protocol: dict[str, int]
    success_share: float | None = Field(None, description="share of its episodes labelled success under its "
                                                          "label source (null: drawn before this was kept)")

    @model_validator(mode="before")
    @classmethod
    def _spec_flat(cls, data: Any) -> Any:
        """The table keeps how the dataset was drawn in one JSON column, `spec`; shown flat."""
        if isinstance(data, Dataset):
            return {column.key: getattr(data, column.key) for column in Dataset.__table__.columns} | data.spec
        return data


class DatasetEpisodeOut(BaseModel):
    id: int
    protocol: str
    num_steps: int
    split: Split
    label: bool | None = Field(description="success under the dataset's label source; its rewards follow it")


class DatasetDetail(DatasetOut):
    """One dataset version in full (`GET /datasets/{name}`)."""
    episodes: list[DatasetEpisodeOut] = Field(description="a page of them (limit, offset; X-Total-Count: "
                                                          "all), train first, then held out, each by id")


class ExportIn(Body):
    format: Literal[*FORMATS] = Field(description="; ".join(f"{k}: {v}" for k, v in FORMATS.items()))
    split: Literal[*EXPORT_SPLITS] = "all"
    version: int | None = Field(None, ge=1, le=MAX_ID, description="default: the latest")
    video: StrictBool = Field(False, description="lerobot only: an mp4 per camera instead of PNG images")


class ExportOut(BaseModel):
    """An export job (`POST /datasets/{name}/exports`): its progress, then its file's link."""
    id: int
    dataset: str
    version: int
    format: str
    split: str
    video: bool
    status: JobStatus
    progress: float
    error: str | None
    file_name: str | None = Field(description="once done")
    bytes: int | None = Field(description="once done")
    download: str | None = Field(description="once done: the file's link, which needs no token and answers Range "
                                             "requests, good until download_expires_at")
    download_expires_at: UTCDatetime | None


class Error(BaseModel):
    """Every refusal (app/api/errors.py)."""
    detail: str = Field(description="which field, and what is allowed")
    errors: list[dict] | None = Field(None, description="a request that failed validation: per field, its "
                                                        "location (loc), message (msg) and type")


class WorkerOut(BaseModel):
    tag: str = Field(description="host:pid")
    kinds: list[str]
    job_id: int | None = Field(description="the job it runs now")
    heartbeat_age_s: float


class Health(BaseModel):
    """Anyone may ask whether the server is up; only researchers and admins learn more (running
    jobs' ids and kinds would let a labeler match new queue items to the job that made them)."""
    status: Literal["ok", "degraded"] = Field(description="degraded: jobs are queued that no live worker takes")
    database: str | None = Field(None, description="researchers and admins only")
    workers: list[WorkerOut] | None = Field(None, description="the live workers: heartbeat within "
                                                              "VBT_WORKER_TIMEOUT_S (researchers and admins only)")
    queued: int | None = Field(None, description="jobs waiting for a worker (researchers and admins only)")
    unserved: list[str] | None = Field(None, description="kinds of queued jobs that no live worker takes "
                                                         "(researchers and admins only)")


# Labeling. What a labeler receives (LabelNext, VoteOut) holds nothing about how an episode was
# made or what others voted: no protocol, operator, policy, length or ground truth.

class VoteIn(Body):
    success: StrictBool = Field(description="true: the final frames show success; false: failure")


class Tally(BaseModel):
    votes: int
    success: int
    failure: int


class FrameImages(BaseModel):
    wrist: str
    overhead: str


class LabelItem(BaseModel):
    key: str = Field(description="the item's opaque key: vote on it, skip it")
    final: FrameImages
    recent: list[FrameImages] = Field(description="frames before the final one, nearest first")


class LabelNext(BaseModel):
    item: LabelItem | None
    remaining: int = Field(description="episodes this labeler may still vote on, skipped ones included")
    tally: Tally


class VoteOut(BaseModel):
    key: str
    success: bool
    tally: Tally


class EpisodeLabel(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    episode_id: int
    decided: bool
    success: bool | None = Field(description="the majority of three votes; null until decided")
    votes: int
    success_votes: int
    round: int = Field(description="1 for the first three votes, +1 per admin reopen; 0: not queued")


class EpisodeDetail(BaseModel):
    """One episode to scrub through (`GET /episodes/{id}/steps`)."""
    episode: EpisodeOut
    steps: list[EpisodeStep]
    label: EpisodeLabel | None = Field(description="votes and the majority once decided; researchers and admins only")


class ReopenIn(Body):
    reason: Reason


class LabelerStats(BaseModel):
    labeler: str
    votes: int
    decided_votes: int
    agreement_with_majority: float | None
    agreement_with_simulator: float | None


class LabelStats(BaseModel):
    queued: int
    decided: int
    unanimous: int
    split: int
    fleiss_kappa: float | None = Field(description="over decided episodes; null when undefined")
    majority_vs_simulator: float | None = Field(description="share of decided episodes where the majority "
                                                            "matches the simulator's ground truth")
    simulator_compared: int
    labelers: list[LabelerStats]


class CalibrationBin(BaseModel):
    low: float
    high: float
    n: int = Field(description="held-out decided episodes whose P(success) falls in [low, high)")
    predicted: float = Field(description="their mean P(success)")
    observed: float = Field(description="the share of them that succeeded (by the majority, or the simulator)")


class SuccessModelOut(BaseModel):
    """The newest success model, measured out of fold: each decided episode predicted by the
    fold that never saw its label."""
    id: int
    job_id: int | None
    created_at: UTCDatetime
    trained_on: int = Field(description="decided episodes, over every fold")
    successes: int = Field(description="of them, decided success")
    accuracy_vs_majority: float | None
    accuracy_vs_simulator: float | None
    simulator_compared: int
    majority_vs_simulator: float | None = Field(description="the labelers' own accuracy on the same episodes")
    calibration_vs_majority: list[CalibrationBin]
    calibration_vs_simulator: list[CalibrationBin]
    predicted: int = Field(description="undecided episodes given a prediction (the queue orders by it)")
    confident_disagreements: int = Field(description="decided episodes flagged model_vs_label")
    left_out: int | None = Field(None, description="decided episodes whose majority the job's first fit contradicted "
                                                   "this confidently: its final models did not train on them "
                                                   "(null: a model trained before pruning)")
    confident: float = Field(description="a prediction this sure of the other outcome raises model_vs_label")


class SuccessModelStatus(BaseModel):
    model: SuccessModelOut | None = Field(description="null until a success job has finished")
    uncertainty_first: bool = Field(description="whether the labeling queue orders by it (VBT_LABEL_QUEUE_UNCERTAINTY_FIRST)")


class LabelerVote(BaseModel):
    labeler: str
    success: bool


class Disagreement(BaseModel):
    episode_id: int
    protocol: str
    majority: bool
    simulator: bool | None
    votes: list[LabelerVote]
    final: FrameImages


# Jobs, checkpoints, values, evaluations (the worker's part).

class NetIn(Body):
    """An explicit network instead of the preset's (small tests, ablations)."""
    # Bounded so that a network too large to train is refused here, not by the worker's memory.
    image_size: int = Field(ge=8, le=512)
    channels: list[Annotated[int, Field(ge=1, le=1024)]] = Field(min_length=1, max_length=6)
    blocks: Annotated[list[Annotated[int, Field(ge=0, le=8)]], Field(min_length=1, max_length=6)] | Annotated[
        int, Field(ge=0, le=8)] = Field(1, description="residual blocks after each stage: one count per stage of "
                                                       "`channels`, or one for all")
    feature_dim: int = Field(ge=1, le=4096)
    hidden_dims: list[Annotated[int, Field(ge=1, le=8192)]] = Field(min_length=1, max_length=6)
    stem: Literal["conv", "patch"] = "conv"


class TrainJobIn(Body):
    kind: Literal["train"]
    dataset: str = Field(min_length=1, max_length=128, pattern=DATASET_NAME)
    version: int | None = Field(None, ge=1, le=MAX_ID, description="default: the latest")
    algo: Literal["bc", "awac", "iql"]
    preset: Literal["small", "paper"] = "small"
    steps: int = Field(10_000, ge=1, le=10_000_000)
    seed: int = Field(0, ge=0, le=2**31 - 1)
    batch_size: int = Field(64, ge=1, le=4096)
    awac_weights: Literal["clipped", "batch"] | None = Field(None, description="AWAC only; default clipped")
    encoders: Literal["shared", "separate"] = Field("shared", description="shared: one encoder for pi, Q and V, trained by Q "
                                         "(fast); separate: pi and V each with their own (the paper's architecture)")
    net: NetIn | None = None


class EvaluateJobIn(Body):
    kind: Literal["evaluate"]
    checkpoint_ids: list[Annotated[int, Field(ge=1, le=MAX_ID)]] = Field(min_length=1, max_length=16,
                                                                      description="the policies under test")
    episodes: int = Field(ge=1, le=10_000)
    seed: int | None = Field(None, ge=0, le=2**31 - 1, description="draws the assignment; default random")


class ReproduceJobIn(Body):
    kind: Literal["reproduce"]
    scale: Literal[*SCALES] = Field("smoke", description="smoke: minutes; small: about two hours on 2 cores; "
                                                          "paper: the paper's sizes, for a GPU")
    seeds: int | None = Field(None, ge=1, le=10, description="training seeds of every model; default the scale's own")
    seed: int = Field(0, ge=0, le=1_000_000, description="the study's seed")


class BranchJobIn(Body):
    """Play on from a stored step: the stored action (or `action`), then the checkpoint's policy."""
    kind: Literal["analyze"]
    checkpoint_id: int = Field(ge=1, le=MAX_ID, description="a checkpoint that learns a Q (IQL, AWAC)")
    episode_id: int = Field(ge=1, le=MAX_ID)
    step: int = Field(ge=0, le=10_000, description="branch at the observation before this action")
    rollouts: int = Field(10, ge=1, le=200)
    seed: int | None = Field(None, ge=0, le=2**31 - 1, description="rollout r samples from seed + r; default random")
    action: StepAction | None = Field(None, description="the first action; default the stored one")


class SuccessJobIn(Body):
    """Train the success model on the decided majority labels (it orders the labeling queue)."""
    kind: Literal["success"]
    steps: int = Field(300, ge=1, le=100_000, description="gradient steps per model")
    members: int = Field(5, ge=1, le=20, description="models per fold, of different seeds, averaged")
    seed: int = Field(0, ge=0, le=2**31 - 1)


JobIn = Annotated[TrainJobIn | EvaluateJobIn | ReproduceJobIn | BranchJobIn | SuccessJobIn, Field(discriminator="kind")]


class QGrid(BaseModel):
    """Q(s_step, a) over dx by dy at the stored dz (`GET /checkpoints/{id}/q-grid`)."""
    checkpoint_id: int
    episode_id: int
    step: int
    dx: list[float] = Field(description="the grid's dx (metres), the stored action's among them")
    dy: list[float]
    dz: float = Field(description="the stored action's, for every cell")
    q_open: list[list[float]] = Field(description="[dy][dx], gripper open")
    q_closed: list[list[float]] = Field(description="[dy][dx], gripper closed")
    stored: dict[str, float] = Field(description="the stored action (dx, dy, dz, gripper, terminate) and its q")


class StudyClaim(BaseModel):
    claim: str
    paper: str
    verdict: Literal["holds", "does not hold", "undetermined"] | None = Field(
        None, description="none in a study reported before verdicts had intervals")
    interval: list[float] | None = Field(None, description="the 95% interval of the claim's quantity, over seeds first")
    holds: bool = Field(description="verdict == 'holds', for older readers")
    measured: str


class StudyOut(BaseModel):
    job_id: int
    scale: str
    seeds: int | None = Field(description="training seeds of every model; null: the scale's own")
    done: list[str] = Field(description="the stages finished so far, of collect, datasets, train, evaluate, "
                                        "analyse, report")
    claims: list[StudyClaim] = Field(description="empty until the report stage is done")
    files: list[str] = Field(description="what GET /api/jobs/{id}/study/{name} serves: REPORT.md, results.json, figures")


class JobOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    kind: JobKind
    status: JobStatus
    params: dict
    progress: float
    error: str | None
    worker: str | None
    attempt: int
    checkpoint_id: int | None = Field(description="the newest checkpoint the job saved")
    metrics: list[dict] | None = Field(description="train: one record per logged step; reproduce: one per "
                                                   "stage reached (stage, share, message); analyze: one per "
                                                   "rollout (return, success), then {summary}; null in lists")
    created_at: UTCDatetime
    started_at: UTCDatetime | None
    heartbeat_at: UTCDatetime | None
    finished_at: UTCDatetime | None

    @classmethod
    def listed(cls, job: Job) -> JobOut:
        """`job` as lists show it: metrics null, since they grow with every logged step."""
        return cls.model_validate({name: None if name == "metrics" else getattr(job, name)
                                   for name in cls.model_fields})


class CheckpointOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    job_id: int | None
    dataset: str
    dataset_version: int
    algo: str
    preset: str
    step: int
    seed: int | None
    beta: float | None
    created_at: UTCDatetime


class EpisodeValues(BaseModel):
    episode_id: int
    checkpoint_id: int
    num_steps: int
    q: list[float] = Field(description="Q(s_t, a_t), one per step")
    v: list[float] = Field(description="V(s_t), one per step")
    g: list[float] = Field(description="G_t, the discounted return-to-go of the episode's stored rewards: "
                                       "what Q(s_t, a_t) should predict")
    gamma: float = Field(description="the discount G uses: the checkpoint's")
    key_events: list[KeyEventOut]


class Stat(BaseModel):
    mean: float | None
    se: float | None = Field(description="standard error of the mean; null under 2 values")
    n: int


class KeyStepValues(BaseModel):
    q: Stat
    v: Stat
    gap: Stat = Field(description="Q - V per episode: below zero where the critic calls the action worse "
                                  "than the policy's average from that state")
    g: Stat = Field(description="G, the realised discounted return-to-go at the key step")
    q_minus_g: Stat = Field(description="Q - G per episode: the critic's error against the return the data realised")


class KeyStepSummary(BaseModel):
    checkpoint_id: int
    dataset: str = Field(description="whose held-out split the episodes come from")
    version: int
    episodes: int = Field(description="n: the held-out vbt episodes holding all three key events")
    episode_ids: list[int] = Field(description="those episodes, the same for every compared checkpoint")
    key_steps: dict[str, KeyStepValues] = Field(description="per kind, Q and V at each episode's first such event")


class CalibrationErrors(BaseModel):
    n: int = Field(description="steps (overall) or episodes (at a key kind) averaged over")
    mean_q_minus_g: float | None = Field(description="the critic's bias: above zero where Q promises more than the data realised")
    mean_abs_q_minus_g: float | None


class CalibrationBins(BaseModel):
    edges: list[float] = Field(description="equal-width bins of G")
    count: list[int]
    mean_g: list[float | None]
    mean_q: list[float | None] = Field(description="a calibrated critic's equals mean_g in every bin")


class Calibration(BaseModel):
    """Q against the realised return G on held-out episodes (`GET /checkpoints/{id}/calibration`)."""
    checkpoint_id: int
    dataset: str = Field(description="whose held-out episodes")
    version: int
    gamma: float
    episodes: int
    overall: CalibrationErrors
    key_steps: dict[str, CalibrationErrors] = Field(description="per kind, at each episode's first such event")
    bins: CalibrationBins


class SplitHistogram(BaseModel):
    counts: list[int]
    density: list[float]
    n: int
    mean: float | None


class QHistograms(BaseModel):
    checkpoint_id: int
    edges: list[float]
    train: SplitHistogram
    heldout: SplitHistogram


class PolicyResult(BaseModel):
    """One checkpoint's rollouts; seed and beta are None for checkpoints registered before
    checkpoints kept their config."""

    checkpoint_id: int
    dataset: str
    dataset_version: int
    algo: str
    seed: int | None
    step: int
    beta: float | None
    episodes: int
    labeled: int
    success_rate: float | None = Field(description="labelers' majority, over labeled episodes")
    success_se: float | None
    sim_success_rate: float | None = Field(description="simulator ground truth, over all episodes")
    sim_success_se: float | None


class EvaluationResults(BaseModel):
    job_id: int
    status: str
    progress: float
    episodes: int
    results: list[PolicyResult]


class ResearchEpisode(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    protocol: str
    num_steps: int
    success: bool | None
    split: Split
