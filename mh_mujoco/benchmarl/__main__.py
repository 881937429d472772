from mh_mujoco.benchmarl.run import main

main()
