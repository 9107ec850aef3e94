"""Grasps with real gripper models beside a springmesh material (`springmesh grasp`): the Robotiq 2F-85 on MuJoCo."""
