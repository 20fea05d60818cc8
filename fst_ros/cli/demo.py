"""The README's main job.

Placeholder until the bag replay lands (issue 6): it checks that the environment works and says
what the finished job will do.
"""
import argparse
import sys


def main(args=None):
    """Run the main job; returns the process exit code (0 on success)."""
    parser = argparse.ArgumentParser(
        prog='fst-demo',
        description='fst_ros main job: replay the bundled underground run through the predictor '
                    '(placeholder until the bag replay lands).')
    parser.parse_args(args)
    import fst_ros
    print(f'fst_ros {fst_ros.__version__}: environment OK.')
    print('placeholder: this command will replay bags/underground_run through the predictor '
          'node and write the output bag, a summary and a plot.')
    return 0


if __name__ == '__main__':
    sys.exit(main())
