"""vsynth: text-driven visual speech synthesis (Thangthai, Milner & Taylor, Interspeech 2016)."""

__version__ = "0.1.0"
