# Parameters of the synthetic vehicle (ROS 2 parameter-file format).
vehicle_sim_node:
  ros__parameters:
    campaign: ''            # campaign YAML; empty: the embedded paper campaign
    seed: -1                # -1: the campaign's own seed
    rate: 1.0               # playback speed, times real time
    gap_s: 1.0              # simulated pause between braking events, s
    loop: false             # start over when the campaign is done
    publish_clock: false    # publish /clock for nodes with use_sim_time
    truth: true             # publish /vehicle/truth/mu_max
