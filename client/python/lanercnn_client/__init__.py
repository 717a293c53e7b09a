"""Python client of the LaneRCNN motion-forecasting service.

    >>> from lanercnn_client import Client, Scene
    >>> with Client("127.0.0.1:50051") as client:
    ...     prediction = client.predict(Scene.from_json("client/examples/demo_intersection_scene.json"))
    ...     for actor_id, f in prediction.forecasts.items():
    ...         print(actor_id, f.method.name, f.modes.shape, f.probabilities)

See docs/python.md.
"""

from lanercnn_client._proto import pb
from lanercnn_client.client import Client, Maps, default_target, map_id_from_path
from lanercnn_client.errors import FieldViolation, LanercnnError, QuotaViolation, ResourceInfo
from lanercnn_client.results import (
    ActorForecast,
    ForecastMethod,
    IngestResult,
    Lane,
    MapInfo,
    Prediction,
    SkippedActor,
    StreamResult,
    BatchResult,
)
from lanercnn_client.scene import Actor, Scene, State

__version__ = "0.1.0"

__all__ = [
    "Client", "Maps", "default_target", "map_id_from_path",
    "LanercnnError", "FieldViolation", "QuotaViolation", "ResourceInfo",
    "ActorForecast", "ForecastMethod", "IngestResult", "Lane", "MapInfo", "Prediction",
    "SkippedActor", "StreamResult", "BatchResult",
    "Actor", "Scene", "State", "pb", "__version__",
]
