"""The world model f (VAE + MDN-RNN): models, data collection (Algorithm 1), training, loading."""

from roadside.attacks.worldmodel.load import list_world_models, load_world_model
from roadside.attacks.worldmodel.models import WorldModel, WorldModelConfig

__all__ = ["WorldModel", "WorldModelConfig", "list_world_models", "load_world_model"]
