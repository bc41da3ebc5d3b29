"""Numerics below both the model and the transcriptions: cubic Hermite bases, Gauss–Legendre rules.

One Hermite basis serves time trajectories (``springocp.transcription``) and spring profiles
(``springocp.model.springs``); it knows neither robots nor NLPs.
"""
