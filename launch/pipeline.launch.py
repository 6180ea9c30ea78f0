"""Start the estimator as separate processes with the shipped parameter files.

    ros2 launch tirefriction_ros pipeline.launch.py
    ros2 launch tirefriction_ros pipeline.launch.py params:=/path/calibrated.yaml
    ros2 launch tirefriction_ros pipeline.launch.py sim:=true record:=true

``sim`` adds the synthetic vehicle, ``record`` the MCAP recorder, and
``use_sim_time`` makes every node follow the simulator's /clock.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'tirefriction_ros'


def generate_launch_description() -> LaunchDescription:
    config = Path(get_package_share_directory(PACKAGE)) / 'config'
    params = LaunchConfiguration('params')
    sim_time = {'use_sim_time': LaunchConfiguration('use_sim_time')}
    estimator = [
        Node(package=PACKAGE, executable=name, name=name, output='screen',
             parameters=[params, sim_time])
        for name in ('wheel_speed_node', 'slip_estimator_node', 'mu_max_classifier_node')
    ]
    return LaunchDescription([
        DeclareLaunchArgument('params', default_value=str(config / 'tirefriction_params.yaml'),
                              description='parameter file of the estimator nodes'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='follow /clock instead of the wall clock'),
        DeclareLaunchArgument('sim', default_value='false',
                              description='also start the synthetic vehicle'),
        DeclareLaunchArgument('record', default_value='false',
                              description='also record the topics to an MCAP bag'),
        *estimator,
        Node(package=PACKAGE, executable='vehicle_sim_node', name='vehicle_sim_node',
             output='screen', condition=IfCondition(LaunchConfiguration('sim')),
             parameters=[str(config / 'vehicle_sim.yaml')]),
        Node(package=PACKAGE, executable='bag_recorder_node', name='bag_recorder_node',
             output='screen', condition=IfCondition(LaunchConfiguration('record')),
             parameters=[str(config / 'bag_recorder.yaml'), sim_time]),
    ])
