"""Agents with navsim's ``AbstractAgent`` interface: baselines now, learned planners later."""

from prodrive.agents.base import AbstractAgent as AbstractAgent
from prodrive.agents.baselines import ConstantVelocityAgent as ConstantVelocityAgent
from prodrive.agents.baselines import HumanAgent as HumanAgent
from prodrive.agents.baselines import PDMClosedAgent as PDMClosedAgent
from prodrive.agents.registry import AGENTS as AGENTS
from prodrive.agents.registry import build_agent as build_agent
