"""The optimal control problem of one horizon: collocation, transcription, derivatives."""
