"""Training, one module per component (tokenizer, lm, diffusion, evaluators) holding only
what is its own — its batches, loss, validation and export — on the one loop they share
(`smoogpt.train.loop`: schedule, resume and save, tqdm, log.json, the loss curve), with the
shared data helpers (`smoogpt.train.data`) and DDP helpers (`smoogpt.train.distributed`).
Every trainer runs as one process or under `torchrun --nproc_per_node=N` without changes."""
