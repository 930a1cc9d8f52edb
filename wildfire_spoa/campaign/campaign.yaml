# The paper's experiments as runs of the main job (`wildfire-spoa reproduce`), in the order they run,
# and the paper's published numbers that results/ puts beside ours. After Table 3, the fewer runs an
# experiment needs the earlier it comes (Fig. 7: one pair; Fig. 4: two more; Fig. 8 and 6: six runs),
# so that a campaign cut short by a lost machine has finished whole experiments, not parts of many.
#   scenarios: scenario names, each trained (MG and MMDP unless `settings` says otherwise), evaluated
#              and reported like `wildfire-spoa run`
#   seeds:     training seeds (default: the preset's)
#   mmdp_seeds: the MMDP side's seeds where fewer than seeds (one optimum for several equilibria; an
#              MG seed without an MMDP run of its own pairs with the lowest); the w = 1 controls
#              train at these seeds too (default: seeds)
#   settings:  which settings to train (default: mg and mmdp); Fig. 8's MG runs borrow scenario1's
#              MMDP run, whose reward does not read the altruism weight
#   behaviour_states: behaviour metrics (Sec. V.C) at these initial fires, in the paper's coordinates
#   nashgap_share: (every experiment with MG runs: the long preset warm-starts them, which the job
#              accepts only with their Nash gap) the Nash gap of each MG run (evaluation.trust.nashgap),
#              after its evaluation: each candidate best response of each agent (every kind of
#              evaluation.trust.nashgap.KINDS) trained for this share of the agent's own training
#              budget, and evaluated with the preset's Nash-gap episodes per fire
#   curves:    plotted as learning curves over its seeds (Fig. 4): a run whose curve results/ lacks
#              is trained again here (default: false)
#   heatmaps:  one figure of the experiment's sPoA heatmaps side by side, results/figures/<heatmaps>.png,
#              rebuilt from every scenario results/ keeps (those collected on other machines too); any
#              stem but Fig. 8's (fig8_*), which results/ draws from the altruism points
#   paper_coordinates: walled (the published environment's, counting from the wall ring: ours plus
#              (1, 1)), the frame of the authors' scripts and so, we take it, of the paper's figures
experiments:
  - id: table3
    title: Table 3 and Fig. 5 (scenarios 1-5), three MG seeds each
    scenarios: [scenario1, scenario2, scenario3, scenario4, scenario5]
    seeds: [0, 1, 2]
    mmdp_seeds: [0]
    nashgap_share: 0.1
    heatmaps: fig5_spoa
  - id: fig9_10
    title: Fig. 9 and 10, behaviour metrics of scenario 3 at a low- and a high-sPoA fire
    scenarios: [scenario3]
    behaviour_states:
      scenario3: [[7, 4], [13, 8]]
    paper_coordinates: walled
    nashgap_share: 0.1
  - id: fig7
    title: Fig. 7, the wind field and the windy scenario's sPoA
    scenarios: [windy1]
    nashgap_share: 0.1
  - id: fig4
    title: Fig. 4, learning curves of three seeds on scenario 1
    scenarios: [scenario1]
    seeds: [0, 1, 2]
    curves: true
    nashgap_share: 0.1
  - id: fig8
    title: Fig. 8, mean dPoA against the altruism weight w, three MG seeds each (one MMDP run, scenario1's)
    # every w has an MG run of its own, scenario1's w = 0.2 too: each point pairs with the one MMDP
    # run that this experiment trains or borrows, whether or not table3's scenario1 pair is here.
    # w = 1 is not in the paper: its MG reward is the MMDP reward, so its point is what separate
    # networks cost without self-interest, the floor the other w's are read against
    scenarios: [scenario1-w0.0, scenario1-w0.2, scenario1-w0.4, scenario1-w0.6, scenario1-w0.8, scenario1-w1.0]
    seeds: [0, 1, 2]
    mmdp_seeds: [0]
    settings: [mg]
    nashgap_share: 0.1
    needs: [table3]
  - id: fig6
    title: Fig. 6, sPoA with 4, 6 and 8 agents (layouts of this project's choosing)
    scenarios: [agents4, agents6, agents8]
    nashgap_share: 0.1
    heatmaps: fig6_spoa

paper:
  table3:  # Table 3 of the paper: ePoA and the expected value, standard deviation and maximum of dPoA
    scenario1: {epoa: 1.22, dpoa_mean: 0.10, dpoa_std: 0.16, dpoa_max: 0.85}
    scenario2: {epoa: 1.18, dpoa_mean: 0.085, dpoa_std: 0.15, dpoa_max: 0.99}
    scenario3: {epoa: 1.11, dpoa_mean: 0.035, dpoa_std: 0.05, dpoa_max: 0.45}
    scenario4: {epoa: 1.47, dpoa_mean: 0.12, dpoa_std: 0.18, dpoa_max: 1.55}
    scenario5: {epoa: 1.30, dpoa_mean: 0.13, dpoa_std: 0.15, dpoa_max: 0.61}
  target_epoa_within: 0.1
