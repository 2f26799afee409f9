# Mix-and-Match (SPEC 3.2): fusion at ceil(alpha L) random indices, new every mini-batch.
_target_: stochmotion.mixmatch.MixAndMatch
alpha: 0.5
# false: past at I, future at I' in the posterior (SPEC); true: the tutorial's way round.
posterior_future_at_indices: false
# position: g(z) = relu(W_g z) gives L values, read at I' (SPEC 3.2, the authors' tutorial);
# rank: z written into the sorted positions of I' (an ablation; older checkpoints are of it).
placement: position
# dim z; null = L - n (rank placement needs exactly that).
latent_size: null
# How tables, figures and sweeps show it (stochmotion.methods; not passed to the class).
report:
  label: Mix-and-Match
  colour: "#d62728"
  order: 40
  rows: [table1, table2, table3]
  figures: [fig4, fig5, fig6]
