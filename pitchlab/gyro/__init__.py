"""gyro"""
