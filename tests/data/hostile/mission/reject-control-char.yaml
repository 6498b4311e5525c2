name: bell
