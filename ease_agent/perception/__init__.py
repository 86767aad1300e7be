"""EASE perception: encoder, LSTM-Event predictor, error map, event boundaries, keyframes."""
