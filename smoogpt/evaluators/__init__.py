"""The evaluator networks: the style classifier and the encoder pieces it shares with the
text–motion retrieval model (smoogpt.eval.retrieval). A stage below the pipeline, which
names an upload's nearest known style with the classifier; their validity measurements,
which need the metrics, live in smoogpt.eval."""
