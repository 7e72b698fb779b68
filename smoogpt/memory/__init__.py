"""The part-motion memory (real part token streams of the train takes with the describer's
texts of every window) and retrieval from it: where the generator's motion knowledge lives
while the language model is trained on CPUs (see smoogpt/memory/store.py)."""

from smoogpt.memory.retrieval import Retrieved, Retriever
from smoogpt.memory.store import MemoryRefused, PartMemory

__all__ = ["PartMemory", "MemoryRefused", "Retriever", "Retrieved"]
