# Posts the review's report on its pull request. Runs in the base repository's context (a token that
# may comment) but never checks out or runs the pull request's code: it only reads the artifact.
name: leaderboard comment
on:
  workflow_run:
    workflows: [leaderboard]
    types: [completed]
permissions:
  pull-requests: write
  actions: read
jobs:
  comment:
    if: github.event.workflow_run.event == 'pull_request'
    runs-on: ubuntu-24.04
    steps:
      - uses: actions/download-artifact@v4
        with:
          name: leaderboard-review
          run-id: ${{ github.event.workflow_run.id }}
          github-token: ${{ secrets.GITHUB_TOKEN }}
      - name: comment
        env: {GH_TOKEN: "${{ secrets.GITHUB_TOKEN }}", GH_REPO: "${{ github.repository }}"}
        run: |
          number=$(tr -cd '0-9' < pr-number.txt)
          [ -n "$number" ] && gh pr comment "$number" --body-file review.md
